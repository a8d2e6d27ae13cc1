// The bench page's one module: starts the worker that holds the bench module and exposes
// `window.benchCall(op, args)` (a promise of the worker's answer) to the driver.

const worker = new Worker( new URL( './worker.mjs', import.meta.url ), { type: 'module' } );
const pending = new Map();
let next = 0;
const log = document.getElementById( 'log' );

worker.onmessage = ( { data } ) => {
	const call = pending.get( data.id );
	if ( ! call ) return;
	pending.delete( data.id );
	log.textContent += `${call.op}: ${data.ok ? 'done' : data.error}\n`;
	if ( data.ok ) call.resolve( data );
	else call.reject( new Error( data.error ) );
};

worker.onerror = ( event ) => {
	const error = new Error( `the bench worker failed: ${event.message ?? 'no message'}` );
	for ( const call of pending.values() ) call.reject( error );
	pending.clear();
};

window.benchCall = ( op, args = {} ) => new Promise( ( resolve, reject ) => {
	const id = next ++;
	pending.set( id, { op, resolve, reject } );
	worker.postMessage( { id, op, args } );
} );
window.benchReady = true;
