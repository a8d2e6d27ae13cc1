// weldpath's page: builds the model, the core's client (a worker), the 3D view and the panels,
// and runs the app's actions (open files, tap points, visibility, registration, exports).
// On first load it opens the sample job from ./sample/ (same origin; nothing is uploaded).

import * as THREE from 'three';
import { Model, IDENTITY, transpose16 } from './model.js';
import { WeldpathClient } from './client.js';
import { Viewer } from './viewer.js';
import { Panels } from './panels.js';
import { Strings } from './strings.js';
import { AddPointCommand, ReplacePointCommand, SetPoseCommand } from './commands.js';

const CAD_EXTENSIONS = [ 'stl', 'obj', 'glb', 'gltf' ];
const SCAN_EXTENSIONS = [ 'ply', 'xyz', 'csv', 'txt', 'pts', 'asc' ];

/** Scan points farther than this from the CAD are shown grey in the distance view, mm. */
const DEVIATION_CUTOFF_MM = 10;

function extension( name ) {
	const dot = name.lastIndexOf( '.' );
	return dot < 0 ? '' : name.slice( dot + 1 ).toLowerCase();
}

function stem( name ) {
	const base = name.split( /[\\/]/ ).pop();
	const dot = base.lastIndexOf( '.' );
	return dot <= 0 ? base : base.slice( 0, dot );
}

function download( text, name, type ) {
	const url = URL.createObjectURL( new Blob( [ text ], { type } ) );
	const a = document.createElement( 'a' );
	a.href = url;
	a.download = name;
	document.body.append( a );
	a.click();
	a.remove();
	setTimeout( () => URL.revokeObjectURL( url ), 10_000 );
}

export class App {
	constructor() {
		const model = this.model = new Model();
		this.client = new WeldpathClient();
		this.timings = {};
		this.tagSequence = 0;
		this.viewer = new Viewer( document.getElementById( 'viewport' ), model, {
			onTap: ( ray ) => this.tapped( ray ),
			onPoseEdited: ( pose ) => model.history.execute( new SetPoseCommand( model, pose ) ),
		} );
		this.panels = new Panels( model, this );
		model.signals.clicksChanged.add( () => this.retag() );
		model.signals.configChanged.add( ( config ) => this.pushConfig( config ) );
		this.client.addEventListener( 'fatal', ( e ) => model.message( Strings.fatal( e.detail ), 'error' ) );
	}

	/** Runs an action, showing its error to the user (once). */
	async guard( action ) {
		try {
			return await action();
		} catch ( error ) {
			if ( error.cancelled ) this.model.message( Strings.cancelled );
			else this.model.message( error.message, 'error' );
			return undefined;
		}
	}

	async start() {
		await this.client.ready;
		this.model.setConfig( await this.client.defaultConfig() );
		const params = new URLSearchParams( location.search );
		if ( params.get( 'sample' ) !== '0' ) await this.openSample();
		// Offline use on the shop floor: cache what was loaded (same origin only).
		if ( 'serviceWorker' in navigator && params.get( 'offline' ) !== '0' ) {
			navigator.serviceWorker.register( './sw.js' ).catch( () => {} );
		}
	}

	async openSample() {
		this.model.message( Strings.loading );
		const fetchBlob = async ( name ) => {
			const response = await fetch( `./sample/${name}` );
			if ( ! response.ok ) throw new Error( `the sample file ${name} is missing (HTTP ${response.status})` );
			return { blob: await response.blob(), name };
		};
		await this.guard( async () => {
			const [ cad, scan, job ] = await Promise.all( [ fetchBlob( 'tjoint.stl' ), fetchBlob( 'scan.ply' ), fetchBlob( 'job.json' ) ] );
			await this.openSet( { cad, scans: [ scan ], job } );
			await this.tagged;
			this.timings.sampleShownMs = performance.now();
			performance.mark( 'weldpath:sample-shown' );
			document.documentElement.dataset.sample = 'shown';
			this.model.message( Strings.sampleShown );
		} );
	}

	// ---- files ----

	openCad( blob, name ) {
		return this.guard( () => this.openSet( { cad: { blob, name } } ) );
	}

	openScans( scans ) {
		return this.guard( () => this.openSet( { scans } ) );
	}

	openJob( blob, name ) {
		return this.guard( () => this.openSet( { job: { blob, name } } ) );
	}

	/** Dropped files, sorted by extension: JSON is a job, STL/OBJ/glTF a CAD model, the rest
	 * scan patches. */
	openDropped( files ) {
		const set = { scans: [] };
		for ( const file of files ) {
			const ext = extension( file.name );
			const item = { blob: file, name: file.name };
			if ( ext === 'json' ) set.job = item;
			else if ( CAD_EXTENSIONS.includes( ext ) ) set.cad = item;
			else if ( SCAN_EXTENSIONS.includes( ext ) ) set.scans.push( item );
			else this.model.message( Strings.unknownFile( file.name ), 'error' );
		}
		return this.guard( () => this.openSet( set ) );
	}

	/** Opens a job, a CAD model and scan patches (any of them), the job's settings first so the
	 * files load in its units, its view, placement and clicks last. */
	async openSet( { cad = null, scans = [], job = null } ) {
		const m = this.model;
		m.setBusy( 'load' );
		try {
			let parsed = null;
			if ( job ) {
				const text = await job.blob.text();
				parsed = await this.client.parseJob( text, job.name );
				const old = m.config;
				m.setConfig( parsed.config );
				if ( ! cad && m.cad && old.units.cad !== parsed.config.units.cad ) cad = m.cad.source;
				if ( scans.length === 0 && m.scan && old.units.scan !== parsed.config.units.scan ) scans = m.scan.sources;
			}
			if ( cad ) await this.loadCad( cad, { keepPoints: Boolean( parsed ) } );
			if ( scans.length ) await this.loadScans( scans );
			if ( parsed ) this.applyJob( parsed );
			else if ( ! m.view ) this.fitView();
		} finally {
			m.setBusy( null );
		}
	}

	async loadCad( { blob, name }, { keepPoints = false } = {} ) {
		const m = this.model;
		const info = await this.client.loadCad( await this.readFile( blob, name ), name, m.config.units.cad );
		m.setProgress( null );
		info.source = { blob, name };
		const sameFile = m.cad && m.cad.sha256 === info.sha256;
		m.setCad( info );
		if ( ! keepPoints && ! sameFile ) {
			m.setClicks( [], - 1 );
			m.history.clear();
		} else {
			this.retag();
		}
		m.message( Strings.loaded( name ) );
	}

	async loadScans( scans ) {
		const m = this.model;
		await this.client.clearScan();
		let info = null;
		for ( const { blob, name } of scans ) {
			info = await this.client.addScan( await this.readFile( blob, name ), name, m.config.units.scan );
			m.setProgress( null );
		}
		info.sources = scans;
		m.setScan( info );
		if ( ! m.cad ) this.retag();
		m.message( Strings.loaded( info.name ) );
	}

	/** A job's view, placement and clicks, as if the user had set them (a fresh history). */
	applyJob( job ) {
		const m = this.model;
		m.jobView = job.view ?? null;
		if ( job.view ) m.setView( job.view );
		else this.fitView();
		m.setPose( job.initial_pose ? transpose16( job.initial_pose ) : IDENTITY.slice() );
		m.setClicks( job.clicks ?? [], - 1 );
		m.history.clear();
	}

	async setUnits( kind, units ) {
		const m = this.model;
		await this.guard( async () => {
			const config = { ...m.config, units: { ...m.config.units, [ kind ]: units } };
			m.setConfig( await this.client.setConfig( config ) );
			if ( kind === 'cad' && m.cad ) await this.openSet( { cad: m.cad.source } );
			if ( kind === 'scan' && m.scan ) await this.openSet( { scans: m.scan.sources } );
		} );
	}

	async pushConfig( config ) {
		await this.guard( async () => {
			await this.client.setConfig( config );
			if ( this.model.verdict && this.model.busy === null ) this.model.setVerdict( await this.client.reevaluate() );
		} );
	}

	// ---- points ----

	/** Tags the clicks for display (after every change of the path). */
	retag() {
		const m = this.model;
		const sequence = ++ this.tagSequence;
		this.tagged = ( async () => {
			if ( ! m.cad && ! m.scan ) return;
			if ( m.clicks.length === 0 ) {
				m.setTagged( { frame: m.cad ? 'cad' : 'robot', points: [] } );
				return;
			}
			try {
				const tagged = await this.client.tag( m.clicks );
				if ( sequence === this.tagSequence ) m.setTagged( tagged );
			} catch ( error ) {
				if ( sequence === this.tagSequence ) {
					m.setTagged( null );
					m.message( error.message, 'error' );
				}
			}
		} )();
		return this.tagged;
	}

	/** A tap with "Add points" on: the camera ray (robot frame) into the CAD's frame (through
	 * the inverse of its placement), checked by the core, added as a command. */
	async tapped( rayInRobot ) {
		const m = this.model;
		let click;
		if ( m.cad ) {
			const cadFromRobot = new THREE.Matrix4().fromArray( m.displayPose ).invert();
			const origin = new THREE.Vector3().fromArray( rayInRobot.origin ).applyMatrix4( cadFromRobot );
			const direction = new THREE.Vector3().fromArray( rayInRobot.direction ).transformDirection( cadFromRobot );
			click = { origin: origin.toArray(), direction: direction.toArray() };
		} else if ( m.scan ) {
			click = rayInRobot;
		} else {
			return;
		}
		const retap = m.tool === 'retap';
		if ( retap && m.selected < 0 ) return m.message( Strings.selectFirst, 'error' );
		const clicks = m.clicks.slice();
		if ( retap ) clicks[ m.selected ] = click;
		else clicks.push( click );
		try {
			await this.client.tag( clicks );
		} catch ( error ) {
			m.message( /does not hit/.test( error.message ) ? Strings.tapMissed : error.message, 'error' );
			return;
		}
		m.history.execute( retap ? new ReplacePointCommand( m, m.selected, click ) : new AddPointCommand( m, click ) );
	}

	/** A file's bytes, reporting progress for large ones (a tablet reads slowly). */
	async readFile( blob, name ) {
		const m = this.model;
		const total = blob.size;
		if ( ! blob.stream || total < 2e6 ) return blob.arrayBuffer();
		const bytes = new Uint8Array( total );
		const reader = blob.stream().getReader();
		let done = 0;
		let shown = 0;
		for ( ;; ) {
			const chunk = await reader.read();
			if ( chunk.done ) break;
			bytes.set( chunk.value, done );
			done += chunk.value.length;
			if ( done - shown > total / 50 ) {
				shown = done;
				m.setProgress( { kind: 'read', fraction: done / total, text: Strings.reading( name, done, total ) } );
			}
		}
		m.setProgress( { kind: 'read', fraction: 1, text: Strings.parsing( name, total / 1e6 ) } );
		return bytes.buffer;
	}

	// ---- views ----

	/** The view visibility is computed from: the on-screen camera (eye, target, up, fov) with
	 * the job view's picture size and clipping planes. */
	visibilityView() {
		return this.model.view ?? this.viewer.viewFromCamera();
	}

	fitView() {
		const view = this.viewer.fit();
		if ( view ) this.model.setView( view );
	}

	scannerView() {
		if ( this.model.jobView ) this.model.setView( this.model.jobView );
	}

	// ---- steps ----

	async computeVisibility() {
		const m = this.model;
		if ( ! m.cad ) return m.message( Strings.needCad, 'error' );
		await this.guard( async () => {
			m.setBusy( 'visibility' );
			try {
				const view = this.visibilityView();
				const pose = m.pose.slice();
				const t0 = performance.now();
				const { depth, width, height, clipFromRobot } = this.viewer.depthFor( view, pose );
				const result = await this.client.computeVisibility( depth, width, height, clipFromRobot, pose, view );
				this.timings.visibilityMs = performance.now() - t0;
				m.setVisibility( { ...result, pose, view } );
			} finally {
				m.setBusy( null );
			}
		} );
	}

	async register() {
		const m = this.model;
		if ( ! m.scan ) return m.message( Strings.needScan, 'error' );
		if ( m.clicks.length === 0 ) return m.message( Strings.needPoints, 'error' );
		if ( m.mode === 'online' ) {
			return this.guard( async () => m.setVerdict( await this.client.planOnline( m.clicks ) ) );
		}
		if ( ! m.visibilityIsCurrent( this.visibilityView() ) ) await this.computeVisibility();
		if ( ! m.visibility ) return;
		return this.guard( async () => {
			m.setBusy( 'register' );
			m.setProgress( null );
			const t0 = performance.now();
			const frames0 = this.viewer.frames;
			try {
				const verdict = await this.client.register( m.clicks, m.pose, ( p ) => m.setProgress( p ) );
				const ms = performance.now() - t0;
				this.timings.register = { ms, iterations: verdict.iterations, frames: this.viewer.frames - frames0, fps: ( this.viewer.frames - frames0 ) / ( ms / 1000 ) };
				m.setProgress( null );
				m.setVerdict( verdict );
				const rangeMm = Math.max( 0.2, 2 * m.config.thresholds.global_mm );
				const values = await this.client.scanDeviations( DEVIATION_CUTOFF_MM );
				m.setDeviations( { values, rangeMm } );
			} finally {
				m.setProgress( null );
				m.setBusy( null );
			}
		} );
	}

	cancelRegistration() {
		this.client.cancel();
	}

	// ---- output ----

	baseName() {
		const m = this.model;
		return stem( ( m.cad ?? m.scan )?.name ?? 'weldpath' );
	}

	async exportXml() {
		await this.guard( async () => {
			const name = `${this.baseName()}.xml`;
			download( await this.client.exportXml(), name, 'application/xml' );
			this.model.message( Strings.exported( name ) );
		} );
	}

	async exportRapid() {
		await this.guard( async () => {
			const name = `${this.baseName()}.mod`;
			download( await this.client.exportRapid(), name, 'text/plain' );
			this.model.message( Strings.exported( name ) );
		} );
	}

	/** The job the CLI takes with --job: clicks (CAD frame), the current view (robot frame),
	 * the current placement before registration (row-major) and the settings. */
	jobObject() {
		const m = this.model;
		return {
			weldpath_job: 1,
			clicks: m.clicks,
			view: this.visibilityView(),
			initial_pose: transpose16( m.pose ),
			config: m.config,
		};
	}

	async saveJob() {
		await this.guard( async () => {
			const name = `${this.baseName()}-job.json`;
			download( await this.client.makeJob( this.jobObject() ), name, 'application/json' );
			this.model.message( Strings.exported( name ) );
		} );
	}

	// ---- checks (tests and diagnostics) ----

	/** GPU/CPU visibility agreement for the current view and placement (fraction of samples). */
	async visibilityAgreement() {
		const view = this.visibilityView();
		const { depth } = this.viewer.depthFor( view, this.model.pose );
		return this.client.visibilityAgreement( depth, view, this.model.pose );
	}

	/** three.js's view-projection for the current view against the core's. */
	async clipMatrices() {
		const view = this.visibilityView();
		const { clipFromRobot } = this.viewer.depthFor( view, this.model.pose );
		return { three: clipFromRobot, core: await this.client.clipFromRobot( view ) };
	}

	/** Where the weld point p2 of point `i` is on screen (client pixels). */
	screenOfPoint( i ) {
		const p = this.model.tagged?.points[ i ];
		return p ? this.viewer.screenOf( p.p2 ) : null;
	}
}

const app = new App();
window.weldpath = app;
app.start();
