// The app side of `make bench` (see BENCHMARKS.md, "The app: Register to verdict"): times the
// page itself, Register to verdict on the sample job (GPU depth pass and readback, the worker and
// its messages, the core's stages, the deviations and their colouring, rendering), beside the
// CLI's plan of the same job (dist/sample) in the same run, and writes bench-output/app.json:
// medians per stage for both sides and the difference broken down.
//
// `node crate/benches/app_bench.mjs` after `make dist`. Serves dist/ with tests/serve.mjs and
// opens it as the end-to-end tests do (playwright-core, the system's Chromium, SwiftShader
// WebGL, 1280x800). Each run is a fresh browser context (no saved job: the sample opens), so
// the first Register computes visibility on the GPU. Nothing in web/ is changed: the bench wraps
// a few of the page's methods from outside (the worker's postMessage and the client's receive,
// viewer.depthFor, viewer.colorScan, renderer.render) and the worker's onmessage/postMessage,
// and reads what the page keeps (window.weldpath.timings, model.verdict.timings: the core's
// seconds per stage from the same stage timer as the CLI's --report).
//   WELDPATH_APP_RUNS=5      measured runs of each side (default 5), after one warm-up run
//   WELDPATH_BENCH_OUT=DIR   write DIR/app.json (default bench-output)
//   WELDPATH_DIST=DIR        the built site (default dist/; its sample/ is the CLI's job too)
//   WELDPATH_CLI=PATH        the CLI (default target/release/weldpath)
//   CHROMIUM=/path           the browser (default /usr/bin/chromium)

import { execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, readdirSync, writeFileSync } from 'node:fs';
import { loadavg, tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { serve } from '../../tests/serve.mjs';

const ROOT = resolve( dirname( fileURLToPath( import.meta.url ) ), '..', '..' );
const DIST = resolve( process.env.WELDPATH_DIST ?? join( ROOT, 'dist' ) );
const SAMPLE = join( DIST, 'sample' );
const CLI = resolve( process.env.WELDPATH_CLI ?? join( ROOT, 'target', 'release', 'weldpath' ) );
const OUT = resolve( process.env.WELDPATH_BENCH_OUT ?? join( ROOT, 'bench-output' ) );
const RUNS = Math.max( 1, Number( process.env.WELDPATH_APP_RUNS ?? 5 ) );
const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
const STAGES = [ 'load_cad', 'load_scan', 'tag', 'visibility', 'register', 'evaluate' ];
// The core's stages inside the app's Register: the scan's preparation (load_scan_in_register)
// happens there, its reading at open; the CLI's load_scan is both.
const CHAIN = [ 'tag', 'visibility', 'register', 'evaluate' ];

const median = ( xs ) => {
	const v = xs.filter( ( x ) => Number.isFinite( x ) ).sort( ( a, b ) => a - b );
	if ( ! v.length ) return null;
	const m = v.length >> 1;
	return v.length % 2 ? v[ m ] : ( v[ m - 1 ] + v[ m ] ) / 2;
};
const round = ( x, d = 1 ) => ( Number.isFinite( x ) ? Number( x.toFixed( d ) ) : null );
const sum = ( xs ) => xs.reduce( ( a, b ) => a + ( Number.isFinite( b ) ? b : 0 ), 0 );

// ---- CPU seconds of the browser's processes (/proc), by process type ----

const TICK = 100; // USER_HZ
function processTree( root ) {
	const parent = new Map();
	for ( const d of readdirSync( '/proc' ) ) {
		if ( ! /^\d+$/.test( d ) ) continue;
		try {
			const stat = readFileSync( `/proc/${d}/stat`, 'utf8' );
			parent.set( Number( d ), Number( stat.slice( stat.lastIndexOf( ')' ) + 2 ).split( ' ' )[ 1 ] ) );
		} catch { /* gone */ }
	}
	const out = [ root ];
	for ( let i = 0; i < out.length; i ++ ) for ( const [ pid, pp ] of parent ) if ( pp === out[ i ] ) out.push( pid );
	return out;
}
function cpuByType( root ) {
	const by = {};
	for ( const pid of processTree( root ) ) {
		try {
			const stat = readFileSync( `/proc/${pid}/stat`, 'utf8' );
			const f = stat.slice( stat.lastIndexOf( ')' ) + 2 ).split( ' ' );
			const cmd = readFileSync( `/proc/${pid}/cmdline`, 'utf8' );
			const type = pid === root ? 'node' : ( /--type=([\w-]+)/.exec( cmd )?.[ 1 ] ?? 'browser' );
			const key = type === 'utility' ? `utility:${/--utility-sub-type=([\w.]+)/.exec( cmd )?.[ 1 ]?.split( '.' ).pop() ?? '?'}` : type;
			by[ key ] = ( by[ key ] ?? 0 ) + ( Number( f[ 11 ] ) + Number( f[ 12 ] ) ) * 1000 / TICK;
			// by thread name too, in the renderer and the GPU process (the worker's thread,
			// the main thread, SwiftShader's threads)
			if ( key === 'renderer' || key === 'gpu-process' ) {
				for ( const tid of readdirSync( `/proc/${pid}/task` ) ) {
					try {
						const t = readFileSync( `/proc/${pid}/task/${tid}/stat`, 'utf8' );
						const name = t.slice( t.indexOf( '(' ) + 1, t.lastIndexOf( ')' ) ).replace( /[\d:/-]+$/, '' ).trim() || '?';
						const g = t.slice( t.lastIndexOf( ')' ) + 2 ).split( ' ' );
						const k = `${key}/${name}`;
						by[ k ] = ( by[ k ] ?? 0 ) + ( Number( g[ 11 ] ) + Number( g[ 12 ] ) ) * 1000 / TICK;
					} catch { /* gone */ }
				}
			}
		} catch { /* gone */ }
	}
	return by;
}
const cpuDelta = ( a, b ) => Object.fromEntries( Object.keys( b ).map( ( k ) => [ k, b[ k ] - ( a[ k ] ?? 0 ) ] ).filter( ( [ , v ] ) => v > 0 ) );

// ---- instrumentation, run inside the page and the worker ----

async function instrumentWorker() {
	// the worker's module sets onmessage before the core boots (and before any call comes)
	while ( typeof self.onmessage !== 'function' ) await new Promise( ( r ) => setTimeout( r, 1 ) );
	const B = self.__bench = { calls: {} };
	const now = () => performance.timeOrigin + performance.now();
	const onmessage = self.onmessage;
	self.onmessage = ( e ) => {
		const d = e.data;
		if ( d && d.id && d.method ) B.calls[ d.id ] = { method: d.method, recv: now(), progress: 0 };
		return onmessage.call( self, e );
	};
	const post = self.postMessage.bind( self );
	self.postMessage = ( msg, transfer ) => {
		const c = msg && msg.id ? B.calls[ msg.id ] : null;
		if ( ! c ) return post( msg, transfer );
		if ( msg.progress ) {
			c.progress ++;
			return post( msg, transfer );
		}
		c.done = now();
		const r = post( msg, transfer );
		c.posted = now();
		return r;
	};
}

function instrumentPage() {
	const app = window.weldpath;
	const now = () => performance.timeOrigin + performance.now();
	const B = window.__bench = { calls: {}, renders: 0, renderMs: 0, inDepth: false, longTaskMs: 0, longTasks: 0, armed: false };
	// the click, as early as the page sees it
	window.addEventListener( 'click', ( e ) => {
		if ( e.target?.closest?.( '#register' ) && ! B.click ) {
			B.click = now();
			B.frames0 = app.viewer.frames;
			B.armed = true;
		}
	}, { capture: true } );
	// worker calls: page post (with its structured clone), page receive of the result
	const worker = app.client.worker;
	const post = worker.postMessage.bind( worker );
	worker.postMessage = ( msg, transfer ) => {
		if ( ! ( B.armed && msg && msg.id && msg.method ) ) return post( msg, transfer );
		const c = B.calls[ msg.id ] = { method: msg.method, post0: now(), progress: 0, progressMs: 0 };
		const r = post( msg, transfer );
		c.post1 = now();
		return r;
	};
	const receive = app.client.receive.bind( app.client );
	app.client.receive = ( data ) => {
		const c = data && B.calls[ data.id ];
		if ( ! c ) return receive( data );
		const t0 = now();
		if ( data.progress ) {
			c.progress ++;
			const r = receive( data );
			c.progressMs += now() - t0;
			return r;
		}
		c.recv = t0;
		return receive( data );
	};
	// the GPU depth pass and its readback
	const depthFor = app.viewer.depthFor.bind( app.viewer );
	app.viewer.depthFor = ( ...args ) => {
		const t0 = now();
		B.inDepth = true;
		try {
			return depthFor( ...args );
		} finally {
			B.inDepth = false;
			if ( B.armed ) B.depth = { start: t0, end: now() };
		}
	};
	// the deviation colouring, then the frame that shows it
	const colorScan = app.viewer.colorScan.bind( app.viewer );
	app.viewer.colorScan = ( deviations ) => {
		const t0 = now();
		const r = colorScan( deviations );
		if ( B.armed && deviations ) B.color = { start: t0, end: now() };
		return r;
	};
	const renderer = app.viewer.renderer;
	const render = renderer.render.bind( renderer );
	renderer.render = ( ...args ) => {
		const t0 = now();
		const r = render( ...args );
		const t1 = now();
		if ( B.armed && ! B.inDepth && ! B.shown ) {
			B.renders ++;
			B.renderMs += t1 - t0;
			if ( B.color ) {
				B.shownRendered = t1;
				requestAnimationFrame( () => {
					B.shown = now();
					B.frames1 = app.viewer.frames;
					B.armed = false;
				} );
			}
		}
		return r;
	};
	app.model.signals.verdictChanged.add( ( v ) => {
		if ( B.armed && v ) {
			B.verdictAt = now();
			B.statusText = document.querySelector( '[role=status]' )?.innerText ?? '';
		}
	} );
	try {
		new PerformanceObserver( ( list ) => {
			for ( const e of list.getEntries() ) {
				const start = performance.timeOrigin + e.startTime;
				if ( B.click && start >= B.click && ( ! B.shown || start < B.shown ) ) {
					B.longTasks ++;
					B.longTaskMs += e.duration;
				}
			}
		} ).observe( { type: 'longtask', buffered: false } );
	} catch { /* no longtask timing */ }
}

// ---- one run of each side ----

async function appRun( browser, url ) {
	const context = await browser.newContext( { viewport: { width: 1280, height: 800 } } );
	try {
		const page = await context.newPage();
		const errors = [];
		page.on( 'pageerror', ( e ) => errors.push( e.message ) );
		let instrumented = null;
		page.on( 'worker', ( w ) => {
			if ( /\/worker\.js/.test( w.url() ) ) instrumented = w.evaluate( instrumentWorker ).then( () => w );
		} );
		const t0 = Date.now();
		await page.goto( url );
		await page.waitForSelector( 'html[data-sample="shown"]', { timeout: 180_000 } );
		const openMs = Date.now() - t0;
		const button = page.getByRole( 'button', { name: 'Register', exact: true } );
		await button.waitFor( { state: 'visible' } );
		await page.waitForFunction( () => ! document.getElementById( 'register' ).disabled, null, { timeout: 60_000 } );
		const worker = await instrumented;
		if ( ! worker ) throw new Error( 'the core\'s worker was not found' );
		await page.evaluate( instrumentPage );
		await page.waitForTimeout( 1000 ); // let the first frames and the autosave settle
		const cpu0 = cpuByType( process.pid );
		await button.click();
		await page.waitForFunction( () => window.__bench.shown, null, { timeout: 300_000, polling: 50 } );
		const cpu1 = cpuByType( process.pid );
		const page_ = await page.evaluate( () => ( {
			bench: { ...window.__bench, calls: window.__bench.calls },
			timings: window.weldpath.timings,
			verdict: {
				verdict: window.weldpath.model.verdict?.verdict, iterations: window.weldpath.model.verdict?.iterations,
				globalRmseMm: window.weldpath.model.verdict?.globalRmseMm, timings: window.weldpath.model.verdict?.timings,
			},
			deviations: window.weldpath.model.deviations?.values?.length ?? 0,
		} ) );
		const wb = await worker.evaluate( () => self.__bench.calls );
		if ( errors.length ) throw new Error( `page errors: ${errors.join( '; ' )}` );
		return { openMs, cpu: cpuDelta( cpu0, cpu1 ), ...summarise( page_, wb ) };
	} finally {
		await context.close();
	}
}

/** One app run's figures (ms) and its partition of click → colouring shown. */
function summarise( { bench: B, timings, verdict, deviations }, workerCalls ) {
	if ( ! /\bGO\b/.test( B.statusText ) || /NO-GO/.test( B.statusText ) ) throw new Error( `the verdict shown is not GO: ${B.statusText}` );
	const core = Object.fromEntries( Object.entries( verdict.timings ?? {} ).map( ( [ k, s ] ) => [ k, s * 1000 ] ) );
	const call = ( method ) => {
		const [ id, c ] = Object.entries( B.calls ).find( ( [ , c ] ) => c.method === method ) ?? [];
		if ( ! c ) return null;
		const w = workerCalls[ id ] ?? {};
		const roundTrip = c.recv - c.post0;
		const inWorker = w.done - w.recv;
		return {
			roundTrip, inWorker, messaging: roundTrip - inWorker, postClone: c.post1 - c.post0,
			resultPost: w.posted - w.done, progress: c.progress, progressHandlingMs: c.progressMs,
		};
	};
	const vis = call( 'computeVisibility' );
	const reg = call( 'register' );
	const dev = call( 'scanDeviations' );
	const wall = B.shown - B.click;
	const gpu = B.depth ? B.depth.end - B.depth.start : 0;
	// The session prepares the scan (voxel grid, k-d tree, normals) lazily, at the first
	// Register, and times it as load_scan (added to the file's reading at open): what the
	// register call spends in the worker outside tag, register and evaluate is that
	// preparation, plus the call's own wasm-bindgen conversions (not separable from outside).
	const regCore = sum( [ core.tag, core.register, core.evaluate ] );
	const scanPrep = reg ? Math.max( 0, reg.inWorker - regCore ) : 0;
	const openScan = Object.values( workerCalls ).filter( ( c ) => [ 'replaceScans', 'addScan', 'addStripeScan' ].includes( c.method ) )
		.reduce( ( a, c ) => a + ( c.done - c.recv ), 0 );
	const coreChain = ( vis ? core.visibility ?? 0 : 0 ) + regCore + scanPrep;
	const glue = vis ? vis.inWorker - ( core.visibility ?? 0 ) : 0;
	const messaging = sum( [ vis?.messaging, reg?.messaging, dev?.messaging ] );
	const colorMs = B.color ? B.color.end - B.color.start : 0;
	const deviationsMs = ( dev?.inWorker ?? 0 ) + colorMs;
	const rest = wall - gpu - coreChain - glue - messaging - deviationsMs;
	core.load_scan_in_register = scanPrep;
	return {
		wallMs: wall,
		verdictShownMs: B.verdictAt - B.click,
		appTimings: timings,
		iterations: verdict.iterations,
		openScanCallInWorkerMs: openScan,
		globalRmseMm: verdict.globalRmseMm,
		scanPoints: deviations,
		coreMs: core,
		calls: { computeVisibility: vis, register: reg, scanDeviations: dev },
		gpuDepthMs: gpu,
		colorMs,
		renders: B.renders,
		renderCallMs: B.renderMs,
		frames: B.frames1 - B.frames0,
		longTasks: B.longTasks,
		longTaskMs: B.longTaskMs,
		parts: {
			gpu_visibility_readback_ms: gpu,
			core_stages_ms: coreChain,
			worker_messaging_copies_ms: messaging + glue,
			worker_messaging_ms: messaging,
			worker_glue_ms: glue,
			deviations_ms: deviationsMs,
			rendering_other_ms: rest,
			// of which: from the colouring's end to the frame after the one that shows it
			// (the render call, then the browser's next frame)
			frame_after_colouring_ms: B.color ? B.shown - B.color.end : null,
			// and before the GPU pass: click to the depth pass (the page's handlers, busy state)
			click_to_depth_pass_ms: B.depth ? B.depth.start - B.click : null,
		},
	};
}

function cliRun() {
	const dir = mkdtempSync( join( tmpdir(), 'weldpath-app-bench-' ) );
	const args = [ 'plan', '--cad', 'tjoint.stl', '--scan', 'scan.ply', '--job', 'job.json', '--out', join( dir, 'x.xml' ), '--report', join( dir, 'r.json' ) ];
	// through bash for its `times` (the CPU the CLI got: user + system); the wall time is the
	// process's alone
	const script = 'a=$(date +%s%N); "$0" "$@" >/dev/null; b=$(date +%s%N); echo "wall $(( (b - a) / 1000 ))"; times';
	const text = execFileSync( 'bash', [ '-c', script, CLI, ...args ], { cwd: SAMPLE, encoding: 'utf8', stdio: [ 'ignore', 'pipe', 'inherit' ] } );
	const wallMs = Number( /wall (\d+)/.exec( text )[ 1 ] ) / 1000;
	const secs = ( m ) => Number( m[ 1 ] ) * 60 + Number( m[ 2 ] );
	const times = [ ...text.split( '\n' )[ 2 ].matchAll( /(\d+)m([\d.]+)s/g ) ];
	const cpuMs = times.length === 2 ? ( secs( times[ 0 ] ) + secs( times[ 1 ] ) ) * 1000 : null;
	const report = JSON.parse( readFileSync( join( dir, 'r.json' ), 'utf8' ) );
	if ( report.verdict !== 'go' ) throw new Error( `the CLI's verdict is ${report.verdict}` );
	const stages = Object.fromEntries( STAGES.map( ( s ) => [ s, report.timings[ `${s}_s` ] * 1000 ] ) );
	return { wallMs, cpuMs, totalMs: report.total_s * 1000, stagesMs: stages, iterations: report.outcome?.registration?.iterations ?? null };
}

// ---- the run ----

function table( rows ) {
	const w = rows[ 0 ].map( ( _, i ) => Math.max( ...rows.map( ( r ) => String( r[ i ] ).length ) ) );
	return rows.map( ( r ) => r.map( ( c, i ) => ( i ? String( c ).padStart( w[ i ] ) : String( c ).padEnd( w[ i ] ) ) ).join( '  ' ) ).join( '\n' );
}

async function main() {
	if ( ! existsSync( join( DIST, 'index.html' ) ) || ! existsSync( join( SAMPLE, 'job.json' ) ) ) throw new Error( 'dist/ is missing: run `make dist`' );
	if ( ! existsSync( CLI ) ) throw new Error( 'the CLI is missing: run `make cli`' );
	mkdirSync( OUT, { recursive: true } );
	const started = Date.now();
	const loadStart = loadavg();
	const uptime = () => {
		try {
			return execFileSync( 'uptime', { encoding: 'utf8' } ).trim();
		} catch {
			return null;
		}
	};
	const uptimeStart = uptime();
	const { server, url } = await serve( DIST, 0 );
	const browser = await chromium.launch( {
		executablePath: CHROMIUM,
		args: [ '--disable-background-networking', '--disable-component-update', '--no-first-run', '--use-angle=swiftshader', '--enable-unsafe-swiftshader' ],
	} );
	const apps = [];
	const clis = [];
	try {
		console.log( `# app bench: 1 warm-up + ${RUNS} runs of each side (Chromium ${browser.version()}, SwiftShader)` );
		await appRun( browser, url );
		cliRun();
		for ( let i = 0; i < RUNS; i ++ ) {
			const a = await appRun( browser, url );
			const c = cliRun();
			apps.push( a );
			clis.push( c );
			console.log( `# run ${i + 1}: app ${a.wallMs.toFixed( 0 )} ms (verdict shown ${a.verdictShownMs.toFixed( 0 )} ms, GPU depth ${a.gpuDepthMs.toFixed( 0 )} ms, ${a.iterations} it.), CLI ${c.wallMs.toFixed( 0 )} ms` );
		}
	} finally {
		const version = browser.version();
		await browser.close();
		await new Promise( ( r ) => server.close( r ) );
		main.chromium = version;
	}

	const med = ( f, xs ) => round( median( xs.map( f ) ) );
	const appCore = Object.fromEntries( [ ...STAGES, 'load_scan_in_register' ].map( ( s ) => [ s, med( ( a ) => a.coreMs[ s ], apps ) ] ) );
	const cliStages = Object.fromEntries( STAGES.map( ( s ) => [ s, med( ( c ) => c.stagesMs[ s ], clis ) ] ) );
	const cliOther = med( ( c ) => c.wallMs - sum( STAGES.map( ( s ) => c.stagesMs[ s ] ) ), clis );
	const parts = Object.fromEntries( Object.keys( apps[ 0 ].parts ).map( ( k ) => [ k, med( ( a ) => a.parts[ k ], apps ) ] ) );
	const callMed = ( m, k ) => med( ( a ) => a.calls[ m ]?.[ k ], apps );
	const cpuKeys = [ ...new Set( apps.flatMap( ( a ) => Object.keys( a.cpu ) ) ) ];
	const app = {
		wall_ms: med( ( a ) => a.wallMs, apps ),
		verdict_shown_ms: med( ( a ) => a.verdictShownMs, apps ),
		open_sample_ms: med( ( a ) => a.openMs, apps ),
		visibility_ms_app: med( ( a ) => a.appTimings.visibilityMs, apps ),
		register_ms_app: med( ( a ) => a.appTimings.register?.ms, apps ),
		iterations: median( apps.map( ( a ) => a.iterations ) ),
		frames: median( apps.map( ( a ) => a.frames ) ),
		fps: med( ( a ) => a.frames / ( a.wallMs / 1000 ), apps ),
		renders: median( apps.map( ( a ) => a.renders ) ),
		render_call_ms: med( ( a ) => a.renderCallMs, apps ),
		long_task_ms: med( ( a ) => a.longTaskMs, apps ),
		gpu_depth_ms: med( ( a ) => a.gpuDepthMs, apps ),
		color_ms: med( ( a ) => a.colorMs, apps ),
		core_ms: appCore,
		calls: Object.fromEntries( [ 'computeVisibility', 'register', 'scanDeviations' ].map( ( m ) => [ m, {
			round_trip_ms: callMed( m, 'roundTrip' ), in_worker_ms: callMed( m, 'inWorker' ), messaging_ms: callMed( m, 'messaging' ),
			post_clone_ms: callMed( m, 'postClone' ), result_post_ms: callMed( m, 'resultPost' ), progress_messages: callMed( m, 'progress' ),
			progress_handling_ms: callMed( m, 'progressHandlingMs' ),
		} ] ) ),
		worker_busy_ms: med( ( a ) => sum( Object.values( a.calls ).map( ( c ) => c?.inWorker ) ), apps ),
		worker_thread_cpu_ms: med( ( a ) => a.cpu[ 'renderer/DedicatedWorker' ], apps ),
		cpu_ms_by_process: Object.fromEntries( cpuKeys.map( ( k ) => [ k, med( ( a ) => a.cpu[ k ] ?? 0, apps ) ] ) ),
		parts,
	};
	const cli = {
		wall_ms: med( ( c ) => c.wallMs, clis ),
		total_ms: med( ( c ) => c.totalMs, clis ),
		cpu_ms: med( ( c ) => c.cpuMs, clis ),
		stages_ms: cliStages,
		other_ms: cliOther,
		iterations: median( clis.map( ( c ) => c.iterations ) ),
	};
	// The difference, app wall − CLI wall, from the medians of each part: what the app adds
	// (GPU pass, messaging, deviations, rendering), the chain's core stages on both sides, and
	// what only the CLI does inside its wall time (reading the files, process and output).
	const cliChain = sum( CHAIN.map( ( s ) => cliStages[ s ] ) ) + cliStages.load_scan;
	const difference = {
		total_ms: round( app.wall_ms - cli.wall_ms ),
		gpu_visibility_readback_ms: parts.gpu_visibility_readback_ms,
		worker_messaging_copies_ms: parts.worker_messaging_copies_ms,
		core_stages_ms: round( parts.core_stages_ms - cliChain ),
		core_stages_by_stage_ms: {
			load_scan: round( appCore.load_scan_in_register - cliStages.load_scan ),
			...Object.fromEntries( CHAIN.map( ( s ) => [ s, round( appCore[ s ] - cliStages[ s ] ) ] ) ),
		},
		deviations_ms: parts.deviations_ms,
		rendering_other_ms: parts.rendering_other_ms,
		cli_loading_ms: round( - cliStages.load_cad ),
		cli_process_output_ms: round( - cliOther ),
		note: 'medians of each part (they add up to the difference of the medians only roughly). core_stages: the app\'s tag, visibility (from the GPU buffer), register, evaluate and the scan\'s preparation (done lazily in Register) against the CLI\'s tag, visibility (CPU rasterizer), register, evaluate and load_scan (reading + preparation; the app reads the scan at open). cli_loading: the CLI\'s CAD reading (the app reads it at open).',
	};
	const result = {
		date: new Date( started ).toISOString(),
		chromium: main.chromium,
		renderer: 'SwiftShader (--use-angle=swiftshader)',
		viewport: '1280x800',
		runs: RUNS,
		warmup: 1,
		total_s: round( ( Date.now() - started ) / 1000, 1 ),
		load_average_start: loadStart,
		load_average_end: loadavg(),
		uptime_start: uptimeStart,
		uptime_end: uptime(),
		job: 'dist/sample: tjoint.stl, scan.ply, job.json',
		app,
		cli,
		difference,
		stages: [
			{ stage: 'load_cad', cli_ms: cliStages.load_cad, app_ms: appCore.load_cad, compare: false, note: 'app: at page open' },
			{ stage: 'load_scan', cli_ms: cliStages.load_scan, app_ms: appCore.load_scan, compare: false, note: 'CLI: read + prepare; app: read at open + prepared in Register' },
			{ stage: 'scan_call_at_open', cli_ms: null, app_ms: med( ( a ) => a.openScanCallInWorkerMs, apps ), compare: false, note: 'app: the scan call at page open, whole time in the worker (reading, SHA-256)' },
			{ stage: 'load_scan_in_register', cli_ms: cliStages.load_scan, app_ms: appCore.load_scan_in_register, compare: true, note: 'app: the scan prepared at the first Register (+ the call\'s conversions); CLI: its whole load_scan' },
			...CHAIN.map( ( s ) => ( { stage: s, cli_ms: cliStages[ s ], app_ms: appCore[ s ], compare: true, note: s === 'visibility' ? 'app: from the GPU depth buffer; CLI: CPU rasterizer' : '' } ) ),
			{ stage: 'gpu_depth_readback', cli_ms: null, app_ms: parts.gpu_visibility_readback_ms },
			{ stage: 'worker_messaging', cli_ms: null, app_ms: parts.worker_messaging_ms },
			{ stage: 'worker_glue', cli_ms: null, app_ms: parts.worker_glue_ms },
			{ stage: 'deviations', cli_ms: null, app_ms: parts.deviations_ms },
			{ stage: 'rendering_other', cli_ms: null, app_ms: parts.rendering_other_ms },
			{ stage: 'of which: frame after colouring', cli_ms: null, app_ms: parts.frame_after_colouring_ms, compare: false },
			{ stage: 'of which: click to depth pass', cli_ms: null, app_ms: parts.click_to_depth_pass_ms, compare: false },
			{ stage: 'process_output', cli_ms: cliOther, app_ms: null },
			{ stage: 'total', cli_ms: cli.wall_ms, app_ms: app.wall_ms },
		],
		raw: { app: apps, cli: clis },
	};
	writeFileSync( join( OUT, 'app.json' ), JSON.stringify( result, null, 1 ) );

	const f = ( v ) => ( v === null || v === undefined ? '–' : v.toFixed( 1 ) );
	console.log( `\n== The app: Register to verdict (median ms of ${RUNS}) vs the CLI's plan ==\n` );
	console.log( table( [ [ 'stage', 'CLI', 'app', 'app − CLI' ], ...result.stages.map( ( r ) => [
		r.stage, f( r.cli_ms ), f( r.app_ms ), r.compare !== false && r.cli_ms !== null && r.app_ms !== null ? f( r.app_ms - r.cli_ms ) : '',
	] ) ] ) );
	console.log( `\nverdict shown ${f( app.verdict_shown_ms )} ms after the click, colouring shown ${f( app.wall_ms )} ms; ${app.frames} frames (${f( app.fps )}/s), ${app.renders} renders (${f( app.render_call_ms )} ms in render calls), long tasks ${f( app.long_task_ms )} ms` );
	console.log( `CPU ms by browser process: ${Object.entries( app.cpu_ms_by_process ).filter( ( [ k ] ) => ! k.includes( '/' ) ).map( ( [ k, v ] ) => `${k} ${f( v )}` ).join( ', ' )}` );
	console.log( `the worker was busy ${f( app.worker_busy_ms )} ms (wall) and its thread got ${f( app.worker_thread_cpu_ms )} ms of CPU; the CLI ran ${f( cli.wall_ms )} ms (wall) on ${f( cli.cpu_ms )} ms of CPU` );
	console.log( `CPU ms by thread: ${Object.entries( app.cpu_ms_by_process ).filter( ( [ k, v ] ) => k.includes( '/' ) && v >= 20 ).sort( ( a, b ) => b[ 1 ] - a[ 1 ] ).map( ( [ k, v ] ) => `${k} ${f( v )}` ).join( ', ' )}` );
	console.log( `difference ${f( difference.total_ms )} ms = GPU depth+readback ${f( difference.gpu_visibility_readback_ms )} + worker messaging/copies ${f( difference.worker_messaging_copies_ms )} + core stages ${f( difference.core_stages_ms )} + deviations ${f( difference.deviations_ms )} + rendering/other ${f( difference.rendering_other_ms )} + CLI-only loading ${f( difference.cli_loading_ms )} + CLI process/output ${f( difference.cli_process_output_ms )}` );
	console.log( `\nwrote ${join( OUT, 'app.json' )}` );
}

main().catch( ( error ) => {
	console.error( error );
	process.exit( 1 );
} );
