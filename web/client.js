// The page's one door to the weldpath core, which runs in a worker (worker.js). This module
// alone knows the message shapes. Every call returns a promise; file bytes and depth buffers
// are transferred, not copied. Registration reports each ICP iteration and can be cancelled.
//
// When the core traps (a panic in wasm) or the worker dies, the calls under way reject with
// the core's message (error.fatal), a new worker is started, and `replay(core)` (set by the
// page) reopens the job in it before any other call goes through: `core` has this client's
// methods and reaches the new worker directly.
//
// Events (an EventTarget): 'restarting' and 'restarted' ({detail: {reason}}) around a restart;
// 'fatal' ({detail: message}) when the core cannot start or keeps failing: the page must be
// reloaded.

/** More crashes than this within CRASH_WINDOW_MS and the client stops restarting. */
const MAX_CRASHES = 3;
const CRASH_WINDOW_MS = 60_000;

export class WeldpathClient extends EventTarget {
	constructor( url = new URL( './worker.js', import.meta.url ) ) {
		super();
		this.url = url;
		this.nextId = 1;
		this.pending = new Map();
		this.registration = null;
		this.replay = null;
		this.crashes = [];
		this.restarts = 0;
		this.broken = null;
		// `core`: this client's methods sent straight to the worker, past the gate (the replay).
		this.core = Object.create( this );
		this.core.call = ( method, args, transfer, onProgress ) => this.send( method, args, transfer, onProgress );
		this.spawn();
		this.ready = this.booted;
	}

	/** Starts a worker; `booted` resolves with the core's version once it is up. */
	spawn() {
		this.booted = new Promise( ( resolve, reject ) => {
			this.resolveBooted = resolve;
			this.rejectBooted = reject;
		} );
		this.booted.catch( () => {} );
		this.started = false;
		const worker = this.worker = new Worker( this.url, { type: 'module' } );
		worker.onmessage = ( event ) => {
			if ( worker === this.worker ) this.receive( event.data );
		};
		worker.onerror = ( event ) => {
			if ( worker !== this.worker ) return;
			event.preventDefault?.();
			const message = `the weldpath worker failed: ${event.message ?? 'unknown error'}`;
			if ( this.started ) this.crashed( message );
			else this.fail( message );
		};
	}

	receive( data ) {
		if ( data.ready ) {
			this.version = data.version;
			this.started = true;
			this.resolveBooted( data.version );
			return;
		}
		if ( data.fatal ) {
			this.fail( data.fatal );
			return;
		}
		if ( data.crashed ) {
			this.crashed( data.crashed );
			return;
		}
		const pending = this.pending.get( data.id );
		if ( ! pending ) return;
		if ( data.progress ) {
			pending.onProgress?.( data.progress );
			return;
		}
		this.pending.delete( data.id );
		if ( data.error ) {
			const error = new Error( data.error.message );
			error.fatal = data.error.fatal;
			error.sessionChanged = data.error.sessionChanged;
			error.cancelled = data.error.message === 'cancelled';
			pending.reject( error );
		} else {
			pending.resolve( data.result );
		}
	}

	/** The core cannot run here: every call fails from now on. */
	fail( message ) {
		const error = new Error( message );
		error.fatal = true;
		this.broken = error;
		this.rejectBooted( error );
		this.rejectPending( error );
		this.dispatchEvent( new CustomEvent( 'fatal', { detail: message } ) );
	}

	rejectPending( error ) {
		for ( const pending of this.pending.values() ) pending.reject( error );
		this.pending.clear();
		this.registration = null;
	}

	/** The core trapped or the worker died: a new worker, the job replayed into it. */
	crashed( reason ) {
		const now = performance.now();
		this.crashes = this.crashes.filter( ( t ) => now - t < CRASH_WINDOW_MS );
		this.crashes.push( now );
		const error = new Error( reason );
		error.fatal = true;
		error.sessionChanged = true;
		this.rejectPending( error );
		this.worker.terminate();
		if ( this.crashes.length > MAX_CRASHES ) {
			this.fail( reason );
			return;
		}
		this.restarts ++;
		this.spawn();
		const ready = this.ready = this.booted.then( async ( version ) => {
			if ( this.replay ) await this.replay( this.core );
			return version;
		} );
		this.dispatchEvent( new CustomEvent( 'restarting', { detail: { reason } } ) );
		ready.then( () => {
			if ( ready === this.ready ) this.dispatchEvent( new CustomEvent( 'restarted', { detail: { reason } } ) );
		}, ( e ) => {
			// A replay that failed without a crash (a crash restarts again by itself).
			if ( ready === this.ready && ! e.fatal ) {
				this.ready = this.booted;
				this.dispatchEvent( new CustomEvent( 'restarted', { detail: { reason, replayError: e } } ) );
			}
		} );
	}

	/** Waits until the core is up and the job is back in it (after a restart). */
	async gate() {
		for ( ;; ) {
			if ( this.broken ) throw this.broken;
			const ready = this.ready;
			try {
				await ready;
			} catch ( error ) {
				if ( ready !== this.ready ) continue;
				throw error;
			}
			if ( ready === this.ready ) return;
		}
	}

	async call( method, args = [], transfer = [], onProgress = null ) {
		await this.gate();
		return this.send( method, args, transfer, onProgress );
	}

	/** Posts a call to the current worker once it has booted (no wait for a replay). */
	async send( method, args = [], transfer = [], onProgress = null ) {
		await this.booted;
		const id = this.nextId ++;
		return new Promise( ( resolve, reject ) => {
			this.pending.set( id, { resolve, reject, onProgress } );
			if ( method === 'register' || method === 'place' ) this.registration = id;
			this.worker.postMessage( { id, method, args }, transfer );
		} ).finally( () => {
			if ( this.registration === id ) this.registration = null;
		} );
	}

	// ---- settings and jobs ----
	defaultConfig() { return this.call( 'defaultConfig' ); }
	/** The default `config.seams` in full (Session.defaultSeamConfig). */
	defaultSeamConfig() { return this.call( 'defaultSeamConfig' ); }
	setConfig( config ) { return this.call( 'setConfig', [ config ] ); }
	/** Parses and checks a job file's text; its settings become the session's. */
	parseJob( text, name ) { return this.call( 'parseJob', [ text, name ] ); }
	/** The job file text (the CLI's --job) from {clicks, view, initial_pose (row-major), config}. */
	makeJob( job ) { return this.call( 'makeJob', [ job ] ); }

	// ---- files (bytes: an ArrayBuffer, transferred) ----
	/** `beside`: a .gltf's files opened with it, {name: Uint8Array} (transferred), or undefined. */
	loadCad( bytes, name, units, beside ) { return this.call( 'loadCad', [ new Uint8Array( bytes ), name, units, beside ?? null ], [ bytes, ...Object.values( beside ?? {} ).map( ( b ) => b.buffer ) ] ); }
	/** Reads a CAD model in a scratch session (the open one is not touched): {name, sha256,
	 * triangles, vertices, aabbMin, aabbMax}, or the core's error. The bytes are copied. */
	probeCad( bytes, name, units, beside ) { return this.call( 'probeCad', [ new Uint8Array( bytes.slice( 0 ) ), name, units, beside ? Object.fromEntries( Object.entries( beside ).map( ( [ k, b ] ) => [ k, b.slice() ] ) ) : null ] ); }
	/** Reads scan patches (as replaceScans takes them) in a scratch session: true, or the
	 * core's error. The bytes are copied; the open scan is not touched. */
	probeScans( patches, units ) {
		const args = patches.map( ( { bytes, name, stripe, beside } ) => ( { bytes: new Uint8Array( bytes.slice( 0 ) ), name, stripe: stripe ?? null, beside: beside ? Object.fromEntries( Object.entries( beside ).map( ( [ k, b ] ) => [ k, b.slice() ] ) ) : null } ) );
		return this.call( 'probeScans', [ args, units ] );
	}
	clearCad() { return this.call( 'clearCad' ); }
	addScan( bytes, name, units ) { return this.call( 'addScan', [ new Uint8Array( bytes ), name, units ], [ bytes ] ); }
	clearScan() { return this.call( 'clearScan' ); }
	/** Replaces the scan by patches [{bytes: ArrayBuffer, name, stripe?}] (transferred), merged
	 * in order; a patch with `stripe: {calibration, calibrationName, pose, poseName}` (texts) is
	 * a stripe image of the structured-light scanner. With `check` they are read in a scratch
	 * session first, so that a bad file leaves the scan and the verdict as they were (then
	 * error.sessionChanged is false). Resolves to the merged scan, as addScan, with
	 * `detections`: per stripe image, the stripes found (see Session.addStripeScan). */
	replaceScans( patches, units, { check = false } = {} ) {
		const args = patches.map( ( { bytes, name, stripe, beside } ) => ( { bytes: new Uint8Array( bytes ), name, stripe: stripe ?? null, beside: beside ?? null } ) );
		return this.call( 'replaceScans', [ args, units, check ], patches.flatMap( ( p ) => [ p.bytes, ...Object.values( p.beside ?? {} ).map( ( b ) => b.buffer ) ] ) );
	}

	// ---- steps ----
	/** Tags clicks for display: {frame: 'cad' | 'robot', points: [{p1, p2, xAxis, yAxis, zAxis}]}. */
	tag( clicks ) { return this.call( 'tag', [ clicks ] ); }
	/** The job's seams tagged for display (Session.tagSeams); rejects naming the seam. */
	tagSeams( seams ) { return this.call( 'tagSeams', [ seams ] ); }
	/** The seam along the CAD's edge between two taps, online the scanned corner's
	 * (Session.followEdge). */
	followEdge( name, start, end, torch ) { return this.call( 'followEdge', [ name, start, end, torch ] ); }
	/** Visibility from a GPU depth buffer (Float32Array, row 0 at the bottom; transferred) of
	 * the CAD at robotFromCad seen from view through clipFromRobot: {samples, gpuSamples,
	 * agreement, coverage, points}. */
	computeVisibility( depth, width, height, clipFromRobot, robotFromCad, view ) {
		return this.call( 'computeVisibility', [ depth, width, height, new Float64Array( clipFromRobot ), new Float64Array( robotFromCad ), view ], [ depth.buffer ] );
	}
	/** Visibility from the core's CPU rasterizer for a view (what the CLI does). */
	computeVisibilityCpu( view, robotFromCad ) { return this.call( 'computeVisibilityCpu', [ view, new Float64Array( robotFromCad ) ] ); }
	/** Fraction of CAD samples on which a GPU depth buffer and the CPU rasterizer agree. */
	visibilityAgreement( depth, view, robotFromCad ) {
		return this.call( 'visibilityAgreement', [ depth, view, new Float64Array( robotFromCad ) ], [ depth.buffer ] );
	}
	/** The core's view-projection for a view, column-major. */
	clipFromRobot( view ) { return this.call( 'clipFromRobot', [ view ] ); }

	/** Registers and checks; onProgress(progress) after each ICP iteration. Rejects with
	 * error.cancelled after cancel(). Resolves to the verdict. */
	register( points, robotFromCad, onProgress ) { return this.call( 'register', [ points, Array.from( robotFromCad ) ], [], onProgress ); }
	/** Places the CAD on the scan with no initial pose (Session.place): `points` the job's
	 * clicks (possibly none) or {seams}, `view` the job's view; onProgress({kind: 'place',
	 * done, total, stage}) after each candidate. Rejects with error.cancelled after cancel().
	 * Resolves to {result: 'placed' | 'ambiguous', robotFromCad, fitness, rmseMm, candidates,
	 * competing: [{robotFromCad, fitness, rmseMm, weldShiftMm}]}. */
	place( points, view, onProgress ) { return this.call( 'place', [ points, view ], [], onProgress ); }
	/** Places the CAD by three taps on it (rays, CAD frame) and three on the scan (rays, robot
	 * frame), Session.placeByPoints: {robotFromCad, fitness, rmseMm}. */
	placeByPoints( cadClicks, scanClicks, view ) { return this.call( 'placeByPoints', [ cadClicks, scanClicks, view ] ); }
	/** Cancels the registration or placement under way (at its next step). */
	cancel() {
		if ( this.registration !== null ) this.worker.postMessage( { id: this.registration, cancel: true } );
	}
	/** Online mode: clicks, or `{seams}` (Session.planOnline). */
	planOnline( points ) { return this.call( 'planOnline', [ points ] ); }
	reevaluate() { return this.call( 'reevaluate' ); }
	scanDeviations( maxMm ) { return this.call( 'scanDeviations', [ maxMm ] ); }
	outcome() { return this.call( 'outcome' ); }
	/** The last plan as a record to keep with the job: {weldpath_result, key, inputs, verdict,
	 * xml, rapid, digest} (Session.result). */
	result() { return this.call( 'result' ); }
	/** Takes back a kept record for the loaded files and settings, `clicks` and the placement
	 * robotFromCad: resolves to its verdict, after which the exports give its files; rejects
	 * naming the input that changed. */
	restoreResult( record, clicks, robotFromCad ) { return this.call( 'restoreResult', [ record, clicks, new Float64Array( robotFromCad ) ] ); }

	// ---- robot (step 6) ----
	/** The built-in robots: [{name, kind, reachMm, limitsDeg, source}]. */
	robots() { return this.call( 'robots' ); }
	/** The sample job's robot cell, as config.robot. */
	sampleRobotConfig() { return this.call( 'sampleRobotConfig' ); }
	/** Checks and sets config.robot (or null); rejects naming the field. */
	setRobot( robot ) { return this.call( 'setRobot', [ robot ] ); }
	/** The arm at path point `point`'s `kind` target: {linkOrigins, robotFromFlange, ...}. */
	robotPose( point, kind ) { return this.call( 'robotPose', [ point, kind ] ); }
	/** The program in `language`: {files: [{name, text}], renamed}; GO only. */
	exportProgram( language ) { return this.call( 'exportProgram', [ language ] ); }
	/** 16 numbers row-major from [x, y, z, rx, ry, rz] (mm, degrees, R = Rz Ry Rx). */
	poseFromXyzRpy( values ) { return this.call( 'poseFromXyzRpy', [ values ] ); }
	/** [x, y, z, rx, ry, rz] of 16 numbers row-major. */
	xyzRpyOfPose( matrix ) { return this.call( 'xyzRpyOfPose', [ matrix ] ); }

	// ---- export ----
	exportXml() { return this.call( 'exportXml' ); }
	exportRapid() { return this.call( 'exportRapid' ); }

	// ---- tests ----
	/** The recovery test's hook: the next call of `method` panics inside the core. */
	crashForTest( method ) { return this.call( 'crashForTest', [ method ] ); }
}
