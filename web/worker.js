// The worker that runs the weldpath core (wasm). Only client.js knows its messages:
//   in:  {id, method, args}            call Session[method](...args)
//        {id, cancel: true}            cancel the registration or placement `id` at its next step
//   out: {ready: true, version}        the core started
//        {fatal: message}              the core could not start (restarting will not help)
//        {crashed: message}            the core trapped (a panic): this worker is done, start
//                                      a new one
//        {id, result} | {id, error: {message, fatal, sessionChanged}} | {id, progress}
// Typed arrays in results are transferred, not copied.
//
// Besides the Session's methods: replaceScans (the scan patches, geometry files or stripe images,
// replaced as one step, checked first in a scratch session when asked, so a bad file leaves the
// session as it was), probeCad and probeScans (a file read in a scratch session: what it is,
// before the page asks whether to replace the open one; the session is not touched) and
// crashForTest (the recovery test's hook: the next call of the named method panics in wasm, or
// with 'uncaught' the worker throws an error nothing catches).
//
// A STEP or IGES CAD model (loadCad, probeCad) goes to the CAD engine first: occt-import-js in a
// worker of its own (occt-worker.js, started the first time one is opened, so the app's first
// load does not fetch the engine), with the core's tessellation settings
// (Session.cadEngineRequest); its arrays, packed by occt.js, go to Session.loadCadTessellated,
// which builds the mesh. The engine is stopped after the core's time bound.

import init, * as core from '../pkg/weldpath.js';
import { engineFormat, packFailure, packResult } from './occt.js';

const { Session, lastPanic, version, poseFromXyzRpy, xyzRpyOfPose } = core;

let session = null;
let crashed = false;
let crashOn = null;
const cancelled = new Set();

// Static methods of Session (no state).
const STATIC = new Set( [ 'defaultConfig', 'defaultSeamConfig', 'clipFromRobot', 'robots', 'sampleRobotConfig' ] );

// Functions of the core outside the Session (no state).
const FREE = { poseFromXyzRpy, xyzRpyOfPose };

let engine = null;

/** The CAD engine's packed result for a STEP or IGES file (see occt.js), from its worker. A
 * failure of the engine is packed too: the core words it, naming the file. */
function tessellate( bytes, name ) {
	const request = Session.cadEngineRequest( name, bytes.length );
	engine ??= new Worker( new URL( './occt-worker.js', import.meta.url ) );
	const worker = engine;
	return new Promise( ( resolve ) => {
		const stop = ( packed ) => {
			clearTimeout( timer );
			worker.onmessage = worker.onerror = null;
			resolve( packed );
		};
		// Past the bound, or after an exception, the engine is not trusted again: a new one next time.
		const drop = () => {
			worker.terminate();
			if ( engine === worker ) engine = null;
		};
		const timer = setTimeout( () => {
			drop();
			stop( packFailure( 2, `no result within ${request.timeoutSeconds} s` ) );
		}, request.timeoutSeconds * 1000 );
		worker.onmessage = ( event ) => {
			const { result, thrown, log } = event.data;
			if ( thrown !== undefined ) {
				drop();
				stop( packFailure( 2, [ log, thrown ].filter( Boolean ).join( '\n' ) ) );
			} else stop( packResult( result, log ) );
		};
		worker.onerror = ( event ) => {
			event.preventDefault?.();
			drop();
			stop( packFailure( 2, `the engine could not start (${event.message ?? 'vendor/occt-import-js missing'})` ) );
		};
		worker.postMessage( { format: request.format, bytes: bytes.slice(), params: request.params } );
	} );
}

/** Loads a CAD model into `target`: a STEP or IGES file through the CAD engine, any other
 * through the core's readers. */
async function loadCadInto( target, bytes, name, units, beside ) {
	const sha = await sha256( bytes );
	if ( engineFormat( name ) ) return target.loadCadTessellated( bytes, await tessellate( bytes, name ), name, sha );
	return target.loadCad( bytes, name, units, sha, beside ?? undefined );
}

function transferables( value ) {
	const out = [];
	const visit = ( v ) => {
		if ( ArrayBuffer.isView( v ) ) out.push( v.buffer );
		else if ( v && typeof v === 'object' && ! Array.isArray( v ) ) for ( const key of Object.keys( v ) ) if ( ArrayBuffer.isView( v[ key ] ) ) out.push( v[ key ].buffer );
	};
	visit( value );
	return out;
}

// One step of the registration (or placement) has run: report it, then yield to the event loop so that a
// cancel message is seen before the next step.
function stepper( id ) {
	return ( progress ) => {
		self.postMessage( { id, progress } );
		return new Promise( ( resolve ) => setTimeout( () => resolve( ! cancelled.has( id ) ), 0 ) );
	};
}

/** A file's hex SHA-256 (the XML records it) from Web Crypto: native code, several times faster
 * than hashing in wasm. Undefined where the page is not a secure context (served over plain
 * http from another machine): the core hashes the file then. */
async function sha256( bytes ) {
	if ( ! self.crypto?.subtle ) return undefined;
	const digest = new Uint8Array( await self.crypto.subtle.digest( 'SHA-256', bytes ) );
	return Array.from( digest, ( b ) => b.toString( 16 ).padStart( 2, '0' ) ).join( '' );
}

/** Adds one patch: a geometry file, or a stripe image with its scanner calibration and pose
 * (texts); `sha` is its digest (or undefined). */
function addPatch( target, { bytes, name, stripe, beside }, units, sha ) {
	if ( ! stripe ) return target.addScan( bytes, name, units, sha, beside ?? undefined );
	return target.addStripeScan( bytes, name, stripe.calibration, stripe.calibrationName, stripe.pose, stripe.poseName, sha );
}

/** Replaces every scan patch. With `check`, the patches are read into a scratch session first:
 * if one is bad, the error comes before the session's scan (and verdict) is touched. The
 * merged scan comes back with `detections`: the stripes found in each stripe image. */
async function replaceScans( patches, units, check ) {
	const digests = await Promise.all( patches.map( ( patch ) => sha256( patch.bytes ) ) );
	if ( check ) {
		const probe = new Session();
		try {
			patches.forEach( ( patch, k ) => addPatch( probe, patch, units, digests[ k ] ) );
		} finally {
			probe.free();
		}
	}
	try {
		session.clearScan();
		let info = null;
		const detections = [];
		for ( const [ k, patch ] of patches.entries() ) {
			info = addPatch( session, patch, units, digests[ k ] );
			if ( info.detection ) detections.push( info.detection );
			delete info.detection;
		}
		if ( info ) info.detections = detections;
		return info;
	} catch ( error ) {
		if ( error && typeof error === 'object' ) error.sessionChanged = true;
		throw error;
	}
}

/** Prepares the scan (normals, indices) once the worker has answered: the user looks at the
 * loaded scan meanwhile, and the first Register does not wait for it. A failure here shows
 * again, and is reported, at the next call that needs the scan. */
function prepareWhenIdle() {
	setTimeout( () => {
		if ( crashed ) return;
		try {
			session.prepareScan();
		} catch {
			// Reported by the next step that needs the scan.
		}
	}, 0 );
}

async function call( id, method, args ) {
	if ( method === 'crashForTest' ) {
		// 'uncaught': the worker itself fails (an error nothing catches), not a wasm trap.
		if ( args[ 0 ] === 'uncaught' ) setTimeout( () => {
			throw new Error( 'weldpath worker: uncaught error for the crash-recovery test' );
		}, 0 );
		else crashOn = args[ 0 ];
		return true;
	}
	if ( crashOn === method ) {
		crashOn = null;
		if ( typeof core.panicForTest === 'function' ) core.panicForTest();
		throw new WebAssembly.RuntimeError( 'unreachable (crash-recovery test)' );
	}
	if ( method === 'register' ) {
		const [ clicks, pose ] = args;
		return session.register( clicks, new Float64Array( pose ), stepper( id ) );
	}
	if ( method === 'place' ) {
		const [ points, view ] = args;
		return session.place( points, view, stepper( id ) );
	}
	if ( method === 'replaceScans' ) {
		const info = await replaceScans( ...args );
		prepareWhenIdle();
		return info;
	}
	if ( method === 'probeCad' ) {
		const [ bytes, name, units, beside ] = args;
		const probe = new Session();
		try {
			const info = await loadCadInto( probe, bytes, name, units, beside );
			return { name: info.name, sha256: info.sha256, triangles: info.triangles, vertices: info.vertices, aabbMin: info.aabbMin, aabbMax: info.aabbMax };
		} finally {
			probe.free();
		}
	}
	if ( method === 'probeScans' ) {
		const [ patches, units ] = args;
		const digests = await Promise.all( patches.map( ( patch ) => sha256( patch.bytes ) ) );
		const probe = new Session();
		try {
			patches.forEach( ( patch, k ) => addPatch( probe, patch, units, digests[ k ] ) );
			return true;
		} finally {
			probe.free();
		}
	}
	if ( method === 'loadCad' ) {
		const [ bytes, name, units, beside ] = args;
		return loadCadInto( session, bytes, name, units, beside );
	}
	if ( method === 'addScan' ) {
		const [ bytes, name, units, beside ] = args;
		const info = session[ method ]( bytes, name, units, await sha256( bytes ), beside ?? undefined );
		if ( method === 'addScan' ) prepareWhenIdle();
		return info;
	}
	if ( STATIC.has( method ) ) return Session[ method ]( ...args );
	if ( Object.hasOwn( FREE, method ) ) return Array.from( FREE[ method ]( new Float64Array( args[ 0 ] ) ) );
	if ( typeof session[ method ] !== 'function' ) throw new Error( `weldpath worker: no method ${method}` );
	return session[ method ]( ...args );
}

function describe( error ) {
	if ( error instanceof WebAssembly.RuntimeError ) {
		return { message: lastPanic() ?? `internal error in weldpath: ${error.message}`, fatal: true, sessionChanged: true };
	}
	const message = error && error.message !== undefined ? error.message : String( error );
	return { message, fatal: false, sessionChanged: Boolean( error?.sessionChanged ) };
}

self.onmessage = async ( event ) => {
	const { id, method, args, cancel } = event.data;
	if ( cancel ) {
		cancelled.add( id );
		return;
	}
	if ( crashed ) {
		self.postMessage( { id, error: { message: 'the weldpath core has stopped', fatal: true, sessionChanged: true } } );
		return;
	}
	try {
		const result = await call( id, method, args ?? [] );
		self.postMessage( { id, result }, transferables( result ) );
	} catch ( error ) {
		const e = describe( error );
		self.postMessage( { id, error: e } );
		// After a trap the wasm instance's memory may be inconsistent: this worker is done.
		if ( e.fatal ) {
			crashed = true;
			self.postMessage( { crashed: e.message } );
		}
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
