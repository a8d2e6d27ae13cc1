// The page's one door to the weldpath core, which runs in a worker (worker.js). This module
// alone knows the message shapes. Every call returns a promise; file bytes and depth buffers
// are transferred, not copied. Registration reports each ICP iteration and can be cancelled.
//
// Events (an EventTarget): 'fatal' ({detail: message}) when the core broke (a panic): the page
// must be reloaded.

export class WeldpathClient extends EventTarget {
	constructor( url = new URL( './worker.js', import.meta.url ) ) {
		super();
		this.worker = new Worker( url, { type: 'module' } );
		this.nextId = 1;
		this.pending = new Map();
		this.registration = null;
		this.ready = new Promise( ( resolve, reject ) => {
			this.resolveReady = resolve;
			this.rejectReady = reject;
		} );
		this.worker.onmessage = ( event ) => this.receive( event.data );
		this.worker.onerror = ( event ) => {
			const message = `the weldpath worker failed: ${event.message ?? 'unknown error'}`;
			this.rejectReady( new Error( message ) );
			this.dispatchEvent( new CustomEvent( 'fatal', { detail: message } ) );
		};
	}

	receive( data ) {
		if ( data.ready ) {
			this.version = data.version;
			this.resolveReady( data.version );
			return;
		}
		if ( data.fatal ) {
			this.rejectReady( new Error( data.fatal ) );
			this.dispatchEvent( new CustomEvent( 'fatal', { detail: data.fatal } ) );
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
			error.cancelled = data.error.message === 'cancelled';
			pending.reject( error );
		} else {
			pending.resolve( data.result );
		}
	}

	async call( method, args = [], transfer = [], onProgress = null ) {
		await this.ready;
		const id = this.nextId ++;
		return new Promise( ( resolve, reject ) => {
			this.pending.set( id, { resolve, reject, onProgress } );
			if ( method === 'register' ) this.registration = id;
			this.worker.postMessage( { id, method, args }, transfer );
		} ).finally( () => {
			if ( this.registration === id ) this.registration = null;
		} );
	}

	// ---- settings and jobs ----
	defaultConfig() { return this.call( 'defaultConfig' ); }
	setConfig( config ) { return this.call( 'setConfig', [ config ] ); }
	/** Parses and checks a job file's text; its settings become the session's. */
	parseJob( text, name ) { return this.call( 'parseJob', [ text, name ] ); }
	/** The job file text (the CLI's --job) from {clicks, view, initial_pose (row-major), config}. */
	makeJob( job ) { return this.call( 'makeJob', [ job ] ); }

	// ---- files (bytes: an ArrayBuffer, transferred) ----
	loadCad( bytes, name, units ) { return this.call( 'loadCad', [ new Uint8Array( bytes ), name, units ], [ bytes ] ); }
	clearCad() { return this.call( 'clearCad' ); }
	addScan( bytes, name, units ) { return this.call( 'addScan', [ new Uint8Array( bytes ), name, units ], [ bytes ] ); }
	clearScan() { return this.call( 'clearScan' ); }

	// ---- steps ----
	/** Tags clicks for display: {frame: 'cad' | 'robot', points: [{p1, p2, xAxis, yAxis, zAxis}]}. */
	tag( clicks ) { return this.call( 'tag', [ clicks ] ); }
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
	register( clicks, robotFromCad, onProgress ) { return this.call( 'register', [ clicks, Array.from( robotFromCad ) ], [], onProgress ); }
	/** Cancels the registration under way (at its next step). */
	cancel() {
		if ( this.registration !== null ) this.worker.postMessage( { id: this.registration, cancel: true } );
	}
	planOnline( clicks ) { return this.call( 'planOnline', [ clicks ] ); }
	reevaluate() { return this.call( 'reevaluate' ); }
	scanDeviations( maxMm ) { return this.call( 'scanDeviations', [ maxMm ] ); }
	outcome() { return this.call( 'outcome' ); }

	// ---- export ----
	exportXml() { return this.call( 'exportXml' ); }
	exportRapid() { return this.call( 'exportRapid' ); }
}
