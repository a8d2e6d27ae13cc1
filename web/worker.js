// The worker that runs the weldpath core (wasm). Only client.js knows its messages:
//   in:  {id, method, args}            call Session[method](...args)
//        {id, cancel: true}            cancel the registration `id` at its next step
//   out: {ready: true, version} | {fatal: message}
//        {id, result} | {id, error: {message, fatal}} | {id, progress}
// Typed arrays in results are transferred, not copied.

import init, { Session, lastPanic, version } from '../pkg/weldpath.js';

let session = null;
const cancelled = new Set();

// Static methods of Session (no state).
const STATIC = new Set( [ 'defaultConfig', 'clipFromRobot' ] );

function transferables( value ) {
	const out = [];
	const visit = ( v ) => {
		if ( ArrayBuffer.isView( v ) ) out.push( v.buffer );
		else if ( v && typeof v === 'object' && ! Array.isArray( v ) ) for ( const key of Object.keys( v ) ) if ( ArrayBuffer.isView( v[ key ] ) ) out.push( v[ key ].buffer );
	};
	visit( value );
	return out;
}

// One step of the registration has run: report it, then yield to the event loop so that a
// cancel message is seen before the next step.
function stepper( id ) {
	return ( progress ) => {
		self.postMessage( { id, progress } );
		return new Promise( ( resolve ) => setTimeout( () => resolve( ! cancelled.has( id ) ), 0 ) );
	};
}

async function call( id, method, args ) {
	if ( method === 'register' ) {
		const [ clicks, pose ] = args;
		return session.register( clicks, new Float64Array( pose ), stepper( id ) );
	}
	if ( STATIC.has( method ) ) return Session[ method ]( ...args );
	if ( typeof session[ method ] !== 'function' ) throw new Error( `weldpath worker: no method ${method}` );
	return session[ method ]( ...args );
}

function describe( error ) {
	if ( error instanceof WebAssembly.RuntimeError ) {
		return { message: lastPanic() ?? `internal error in weldpath: ${error.message}`, fatal: true };
	}
	return { message: error && error.message !== undefined ? error.message : String( error ), fatal: false };
}

self.onmessage = async ( event ) => {
	const { id, method, args, cancel } = event.data;
	if ( cancel ) {
		cancelled.add( id );
		return;
	}
	try {
		const result = await call( id, method, args ?? [] );
		self.postMessage( { id, result }, transferables( result ) );
	} catch ( error ) {
		const e = describe( error );
		self.postMessage( { id, error: e } );
		if ( e.fatal ) self.postMessage( { fatal: e.message } );
	} finally {
		cancelled.delete( id );
	}
};

init().then( () => {
	session = new Session();
	self.postMessage( { ready: true, version: version() } );
}, ( error ) => {
	self.postMessage( { fatal: `the weldpath core could not start: ${error.message}` } );
} );
