// The bench worker: loads the bench module (the weldpath-bench-wasm crate, target/pkg-bench, served
// as /pkg/), fetches the case files (served as /cases/) into the `Bench` handle and runs the
// measurements it is asked for. Every answer carries the wasm memory's size after the call.

import init, { Bench } from '/pkg/weldpath_bench_wasm.js';

let wasm = null;
let bench = null;

/** The smallest step of performance.now() seen in a short busy loop, ms. */
function timerResolution() {
	let best = Infinity;
	let last = performance.now();
	const end = last + 50;
	while ( last < end ) {
		const now = performance.now();
		if ( now > last ) {
			best = Math.min( best, now - last );
			last = now;
		}
	}
	return best;
}

async function fetchCase( name ) {
	const response = await fetch( `/cases/${name}` );
	if ( ! response.ok ) throw new Error( `${name}: HTTP ${response.status} (run the native bench first: it writes the cases)` );
	return new Uint8Array( await response.arrayBuffer() );
}

// The case files' bytes on the JS side too: the plan's SHA-256 comes from Web Crypto, as in the
// app's worker.
const loaded = new Map();

async function load( files ) {
	let bytes = 0;
	for ( const name of files ) {
		const data = await fetchCase( name );
		bytes += data.length;
		bench.addFile( name, data );
		loaded.set( name, data );
	}
	return { bytes };
}

async function sha256( bytes ) {
	const digest = new Uint8Array( await crypto.subtle.digest( 'SHA-256', bytes ) );
	return Array.from( digest, ( b ) => b.toString( 16 ).padStart( 2, '0' ) ).join( '' );
}

/** The app worker's hashing of the plan's two files with Web Crypto: the digests and the median
 * time of each over 9 runs (ms), for `Bench.plan` to add to its steps. */
async function digests( names ) {
	const out = { hex: [], ms: [] };
	for ( const name of names ) {
		const bytes = loaded.get( name );
		if ( ! bytes ) throw new Error( `${name} is not loaded` );
		const times = [];
		let hex = null;
		for ( let k = 0; k < 9; k ++ ) {
			const t = performance.now();
			hex = await sha256( bytes );
			times.push( performance.now() - t );
		}
		times.sort( ( a, b ) => a - b );
		out.hex.push( hex );
		out.ms.push( times[ 4 ] );
	}
	return out;
}

async function plan( { cad, size } ) {
	const d = await digests( [ `cad_${cad}.stl`, `scan_${size}.ply` ] );
	return JSON.parse( bench.plan( cad, size, d.hex[ 0 ], d.hex[ 1 ], new Float64Array( d.ms ) ) );
}

async function planSeams( { size } ) {
	const d = await digests( [ 'cad_fine.stl', `scan_${size}.ply` ] );
	return JSON.parse( bench.planSeams( size, d.hex[ 0 ], d.hex[ 1 ], new Float64Array( d.ms ) ) );
}

/** Every measurement once on the small cases (the coarse CAD standing in for the fine one), in a
 * bench of its own whose results are dropped: V8 first runs wasm code from its baseline compiler
 * and tiers hot functions up as they run (a call that is running does not switch), so without
 * this the first run of a long measurement would time baseline code. */
async function warmup( { size } ) {
	const t = performance.now();
	const warm = new Bench( true );
	const coarse = await fetchCase( 'cad_coarse.stl' );
	warm.addFile( 'cad_coarse.stl', coarse );
	warm.addFile( 'cad_fine.stl', coarse );
	for ( const name of [ `scan_${size}.ply`, `visible_${size}.ply` ] ) warm.addFile( name, await fetchCase( name ) );
	warm.scanner();
	warm.cad();
	warm.scan( size, true );
	warm.plan( 'coarse', size, undefined, undefined, undefined );
	// The seam job's taps hit the coarse CAD (the same surface) as they hit the fine one.
	warm.planSeams( size, undefined, undefined, undefined );
	warm.robot();
	warm.placement();
	const pcd = await fetch( `/cases/scan_${size}.pcd` );
	if ( pcd.ok ) {
		warm.addFile( `scan_${size}.pcd`, new Uint8Array( await pcd.arrayBuffer() ) );
		warm.formats( size );
	}
	warm.free();
	return { warmup_ms: performance.now() - t };
}

const ops = {
	async init( { quick } ) {
		wasm = await init();
		bench = new Bench( Boolean( quick ) );
		return {
			crossOriginIsolated: self.crossOriginIsolated,
			timerResolutionMs: timerResolution(),
			userAgent: navigator.userAgent,
			hardwareConcurrency: navigator.hardwareConcurrency,
		};
	},
	load: ( { files } ) => load( files ),
	warmup,
	drop( { files } ) {
		for ( const name of files ) {
			bench.dropFile( name );
			loaded.delete( name );
		}
		return {};
	},
	cad: () => JSON.parse( bench.cad() ),
	scan: ( { size, cadToScan } ) => JSON.parse( bench.scan( size, Boolean( cadToScan ) ) ),
	plan,
	planSeams,
	seamFit: ( { size } ) => JSON.parse( bench.seamFit( size ) ),
	robot: () => JSON.parse( bench.robot() ),
	placement: () => JSON.parse( bench.placement() ),
	formats: ( { size } ) => JSON.parse( bench.formats( size ) ),
	scanner: () => JSON.parse( bench.scanner() ),
};

self.onmessage = async ( { data } ) => {
	const { id, op, args } = data;
	try {
		if ( ! ops[ op ] ) throw new Error( `unknown bench operation ${op}` );
		if ( op !== 'init' && ! bench ) throw new Error( 'init first' );
		const result = await ops[ op ]( args ?? {} );
		postMessage( { id, ok: true, result, memoryBytes: wasm.memory.buffer.byteLength } );
	} catch ( error ) {
		postMessage( { id, ok: false, error: String( error?.message ?? error ) } );
	}
};
