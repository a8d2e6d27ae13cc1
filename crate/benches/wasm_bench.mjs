// The wasm side of `make bench` (see BENCHMARKS.md): runs the bench module (weldpath-bench-wasm)
// (target/pkg-bench, `make bench-wasm-pkg`) in headless Chromium on the cases the native bench
// wrote (bench-output/cases, described by cases.json) and writes bench-output/wasm.json with the
// native case keys: {"cases": {"icp_p2pl_100k": {"median_ms": ...}, ...}}.
//
// `node crate/benches/wasm_bench.mjs` (`make bench-wasm` builds the package first). Serves the page
// crate/benches/wasm/ (not part of dist/), the package as /pkg/ and the cases as /cases/ from one
// cross-origin-isolated origin (COOP/COEP: performance.now() then ticks in 5 µs, not 100 µs), and
// drives the page as the end-to-end tests do (playwright-core, the system's Chromium). The bench
// runs in a worker. The same switches as the native bench:
//   WELDPATH_BENCH_OUT=DIR     read DIR/cases, write DIR/wasm.json (default bench-output)
//   WELDPATH_BENCH_SIZES=20k,1m  the scan sizes (default: those in cases.json)
//   WELDPATH_BENCH_QUICK=1     one run of each measurement (a smoke test, not a measurement)
//   WELDPATH_BENCH_C2S=20k,100k  the sizes that also time the cad_to_scan ICP (default 20k,100k;
//                              at 1M it needs minutes natively)
//   WELDPATH_BENCH_ONLY=plan   only the whole plans (after the warm-up), the seam job's too;
//                              a comma list runs several parts (robot,formats,seams)
//   WELDPATH_BENCH_ONLY=robot  only the IK (robot_ik_10k_*) and programs_2000
//   WELDPATH_BENCH_ONLY=formats  only the scans read as binary PCD (parse_pcd_<size>)
//   WELDPATH_BENCH_ONLY=seams  only the seams: seam_follow_fine (with the CAD stages it needs),
//                              seam_fit_<size> (at a registration not timed) and the whole plan
//                              of the 2,000-point seam job (plan_seams_fine_<size>)
//   WELDPATH_BENCH_ONLY=seamplan  only the whole plan of the 2,000-point seam job
//   WELDPATH_BENCH_ONLY=placement  only the automatic placement on the fine CAD (place_1m)
//   CHROMIUM=/path             the browser (default /usr/bin/chromium)

import { createServer } from 'node:http';
import { existsSync, readFileSync, writeFileSync } from 'node:fs';
import { readFile, stat } from 'node:fs/promises';
import { loadavg } from 'node:os';
import { dirname, extname, join, normalize, resolve, sep } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const ROOT = resolve( dirname( fileURLToPath( import.meta.url ) ), '..', '..' );
const OUT = resolve( process.env.WELDPATH_BENCH_OUT ?? join( ROOT, 'bench-output' ) );
const CASES = join( OUT, 'cases' );
const PKG = join( ROOT, 'target', 'pkg-bench' );
const PAGE = join( ROOT, 'crate', 'benches', 'wasm' );
const list = ( v ) => v.split( ',' ).map( ( s ) => s.trim() ).filter( Boolean );
const ONLY = new Set( list( process.env.WELDPATH_BENCH_ONLY ?? '' ) );
const PARTS = [ 'plan', 'robot', 'formats', 'seams', 'seamplan', 'placement' ];
for ( const part of ONLY ) {
	if ( ! PARTS.includes( part ) ) {
		console.error( `wasm bench: WELDPATH_BENCH_ONLY: ${part} is none of ${PARTS.join( ', ' )}` );
		process.exit( 1 );
	}
}
const ALL = ONLY.size === 0;
/** Whether the part `name` runs (all of them without WELDPATH_BENCH_ONLY). */
const runs = ( name ) => ALL || ONLY.has( name );
const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
const QUICK = ( process.env.WELDPATH_BENCH_QUICK ?? '0' ) !== '0';

const MIME = {
	'.html': 'text/html; charset=utf-8',
	'.js': 'text/javascript; charset=utf-8',
	'.mjs': 'text/javascript; charset=utf-8',
	'.json': 'application/json; charset=utf-8',
	'.wasm': 'application/wasm',
};

/** Serves `mounts` ({'/prefix/': dir}) on 127.0.0.1, cross-origin isolated. */
function serve( mounts ) {
	const server = createServer( async ( req, res ) => {
		try {
			const path = decodeURIComponent( new URL( req.url, 'http://localhost' ).pathname );
			const prefix = Object.keys( mounts ).filter( ( p ) => path.startsWith( p ) ).sort( ( a, b ) => b.length - a.length )[ 0 ];
			if ( ! prefix ) return void res.writeHead( 404 ).end( 'not found' );
			const root = mounts[ prefix ];
			let file = normalize( join( root, path.slice( prefix.length ) ) );
			if ( file !== root && ! file.startsWith( root + sep ) ) return void res.writeHead( 403 ).end( 'forbidden' );
			let info = await stat( file ).catch( () => null );
			if ( info?.isDirectory() ) {
				file = join( file, 'index.html' );
				info = await stat( file ).catch( () => null );
			}
			if ( ! info ) return void res.writeHead( 404 ).end( 'not found' );
			const body = await readFile( file );
			res.writeHead( 200, {
				'content-type': MIME[ extname( file ) ] ?? 'application/octet-stream',
				'content-length': body.length,
				'cache-control': 'no-store',
				'cross-origin-opener-policy': 'same-origin',
				'cross-origin-embedder-policy': 'require-corp',
				'cross-origin-resource-policy': 'same-origin',
			} );
			res.end( body );
		} catch ( error ) {
			res.writeHead( 500 ).end( String( error ) );
		}
	} );
	return new Promise( ( done, fail ) => {
		server.once( 'error', fail );
		server.listen( 0, '127.0.0.1', () => done( { server, url: `http://127.0.0.1:${server.address().port}/` } ) );
	} );
}

function fail( message ) {
	console.error( `wasm bench: ${message}` );
	process.exit( 1 );
}

if ( ! existsSync( join( PKG, 'weldpath_bench_wasm_bg.wasm' ) ) ) fail( `${PKG} is missing: run \`make bench-wasm-pkg\`` );
// WELDPATH_BENCH_ONLY=placement needs only cad_fine.stl (the native bench's run of that part
// writes it, without cases.json).
const placementOnly = ONLY.size === 1 && ONLY.has( 'placement' );
if ( ! placementOnly && ! existsSync( join( CASES, 'cases.json' ) ) ) fail( `${CASES}/cases.json is missing: run \`cargo bench -p weldpath --bench pipeline\` first (it writes the cases)` );
if ( placementOnly && ! existsSync( join( CASES, 'cad_fine.stl' ) ) ) fail( `${CASES}/cad_fine.stl is missing: run \`WELDPATH_BENCH_ONLY=placement cargo bench -p weldpath --bench pipeline\` first (it writes it)` );
const manifest = placementOnly ? {} : JSON.parse( readFileSync( join( CASES, 'cases.json' ), 'utf8' ) );
const available = ( manifest.scans ?? [] ).map( ( s ) => s.size );
const sizes = process.env.WELDPATH_BENCH_SIZES ? list( process.env.WELDPATH_BENCH_SIZES ).filter( ( s ) => available.includes( s ) ) : available;
const c2s = list( process.env.WELDPATH_BENCH_C2S ?? '20k,100k' );

const started = Date.now();
const loadStart = loadavg();
const cases = {};
const { server, url } = await serve( { '/': PAGE, '/pkg/': PKG, '/cases/': CASES } );
const browser = await chromium.launch( {
	executablePath: CHROMIUM,
	args: [ '--disable-background-networking', '--disable-component-update', '--no-first-run' ],
} );
let info;
try {
	const page = await browser.newPage();
	page.setDefaultTimeout( 0 );
	page.on( 'console', ( m ) => console.log( `[page ${m.type()}] ${m.text()}` ) );
	page.on( 'pageerror', ( e ) => console.log( `[page error] ${e.message}` ) );
	page.on( 'worker', ( w ) => w.on( 'console', ( m ) => console.log( `[worker ${m.type()}] ${m.text()}` ) ) );
	await page.goto( url );
	await page.waitForFunction( () => window.benchReady === true, null, { timeout: 30_000 } );
	const call = async ( op, args = {} ) => {
		const t = Date.now();
		const answer = await page.evaluate( ( [ o, a ] ) => window.benchCall( o, a ), [ op, args ] );
		const memory = ( answer.memoryBytes / 2 ** 20 ).toFixed( 0 );
		if ( ! [ 'load', 'drop', 'warmup' ].includes( op ) ) {
			for ( const [ key, value ] of Object.entries( answer.result ) ) {
				if ( typeof value !== 'object' || value === null || ! ( 'reps' in value ) ) continue;
				cases[ key ] = { ...value, wasm_memory_mb: Number( memory ) };
				const median = value.median_ms === null ? `> ${value.measured_ms} (stopped)` : value.median_ms.toFixed( 3 );
				console.log( `[${( ( Date.now() - started ) / 1000 ).toFixed( 1 ).padStart( 6 )} s] ${key.padEnd( 30 )} median ${String( median ).padStart( 12 )} ms  min ${( value.min_ms ?? NaN ).toFixed( 3 ).padStart( 10 )} ms  x${value.reps}${value.batch ? ` (batches of ${value.batch})` : ''}  wasm memory ${memory} MB` );
			}
		}
		return { ...answer, seconds: ( Date.now() - t ) / 1000 };
	};
	info = ( await call( 'init', { quick: QUICK } ) ).result;
	info.chromium = browser.version();
	console.log( `Chromium ${info.chromium}, cross-origin isolated: ${info.crossOriginIsolated}, timer resolution ${info.timerResolutionMs} ms; sizes ${sizes.join( ', ' )}` );

	if ( ! QUICK && ! placementOnly ) {
		const warm = await call( 'warmup', { size: sizes[ 0 ] ?? '20k' } );
		console.log( `warm-up (every measurement once on the coarse CAD and scan ${sizes[ 0 ] ?? '20k'}): ${( warm.result.warmup_ms / 1000 ).toFixed( 1 )} s` );
	}
	if ( runs( 'robot' ) ) await call( 'robot' );
	if ( runs( 'placement' ) ) {
		await call( 'load', { files: [ 'cad_fine.stl' ] } );
		// Alone, without the warm-up's cases: one run first (V8 tiers the code up), then the timed.
		if ( placementOnly && ! QUICK ) await call( 'placement' );
		await call( 'placement' );
	}
	if ( ALL ) await call( 'scanner' );
	// The binary PCD beside each PLY (the native bench writes it; cases.json lists them).
	const pcds = ( manifest.pcd ?? [] ).map( ( p ) => p.size );
	if ( runs( 'formats' ) ) {
		for ( const size of sizes.filter( ( s ) => pcds.includes( s ) ) ) {
			await call( 'load', { files: [ `scan_${size}.pcd` ] } );
			await call( 'formats', { size } );
			await call( 'drop', { files: [ `scan_${size}.pcd` ] } );
		}
	}
	const plans = runs( 'plan' );
	const seamPlans = plans || runs( 'seams' ) || runs( 'seamplan' );
	if ( plans || seamPlans ) {
		await call( 'load', { files: [ 'cad_coarse.stl', 'cad_fine.stl' ] } );
		if ( runs( 'seams' ) ) await call( 'cad' );
		for ( const size of sizes ) {
			if ( ALL || runs( 'seams' ) ) {
				const files = [ `scan_${size}.ply`, `visible_${size}.ply` ];
				await call( 'load', { files } );
				if ( ALL ) await call( 'scan', { size, cadToScan: ! QUICK && c2s.includes( size ) } );
				else await call( 'seamFit', { size } );
				await call( 'drop', { files: [ `visible_${size}.ply` ] } );
			} else {
				await call( 'load', { files: [ `scan_${size}.ply` ] } );
			}
		}
		// The whole plan from the files' bytes; plan_fine_1m is the end to end of the issue.
		if ( plans ) {
			for ( const cad of [ 'coarse', 'fine' ] ) {
				for ( const size of sizes ) await call( 'plan', { cad, size } );
			}
		}
		// The whole plan of the 2,000-point seam job (issue 14), fine CAD.
		if ( seamPlans ) {
			for ( const size of sizes ) await call( 'planSeams', { size } );
		}
	}
} finally {
	await browser.close();
	server.close();
}

const wasmBytes = readFileSync( join( PKG, 'weldpath_bench_wasm_bg.wasm' ) ).length;
const result = {
	started_unix: Math.round( started / 1000 ),
	load_average_start: loadStart.map( ( x ) => Number( x.toFixed( 2 ) ) ),
	load_average_end: loadavg().map( ( x ) => Number( x.toFixed( 2 ) ) ),
	implementation: 'weldpath wasm (bench build of the module, in a worker, headless Chromium)',
	chromium: info.chromium,
	user_agent: info.userAgent,
	cross_origin_isolated: info.crossOriginIsolated,
	timer_resolution_ms: info.timerResolutionMs,
	module_bytes: wasmBytes,
	threads: 1,
	quick: QUICK,
	only: ALL ? null : [ ...ONLY ],
	total_s: Number( ( ( Date.now() - started ) / 1000 ).toFixed( 1 ) ),
	cases,
};
writeFileSync( join( OUT, 'wasm.json' ), JSON.stringify( result, null, 1 ) + '\n' );
console.log( `wrote ${join( OUT, 'wasm.json' )} (${result.total_s} s)` );
