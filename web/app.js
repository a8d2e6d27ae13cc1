// weldpath's page: builds the model, the core's client (a worker), the 3D view and the panels,
// and runs the app's actions (open files, tap points, visibility, registration, exports).
// On start it restores the job saved on this device (storage.js) or, on a first visit, opens
// the sample job from ./sample/ (same origin; nothing is uploaded). A file that cannot be read
// leaves the open job as it was; a crashed core is restarted with the job replayed into it.

import * as THREE from 'three';
import { Model, IDENTITY, transpose16 } from './model.js';
import { WeldpathClient } from './client.js';
import { Viewer } from './viewer.js';
import { Panels } from './panels.js';
import { StripePanel } from './stripes.js';
import { Strings, applyStrings } from './strings.js';
import { AddPointCommand, ReplacePointCommand, ReplaceFileCommand, SetPoseCommand, SetSeamsCommand, commandFromJSON } from './commands.js';
import { SeamsPanel } from './seams.js';
import { RobotPanel } from './robot.js';
import { JobStore, Autosave } from './storage.js';
import { TabGuard } from './tabs.js';
import { safeStem } from './names.js';
import { sortFiles, readFile, patchOf, scanSource, besideOf } from './intake.js';

/** Scan points farther than this from the CAD are shown grey in the distance view, mm. */
const DEVIATION_CUTOFF_MM = 10;

/** Whether two CAD models the core read are the same part (another file format of it): the
 * same triangle count and bounding box (to 1e-4 of its diagonal), from the core's figures. */
function samePart( a, b ) {
	if ( ! a || ! b || a.triangles !== b.triangles || ! a.aabbMin || ! b.aabbMin ) return false;
	const corners = [ ...a.aabbMin, ...a.aabbMax ].map( ( v, i ) => v - [ ...b.aabbMin, ...b.aabbMax ][ i ] );
	const diagonal = Math.hypot( ...a.aabbMax.map( ( v, i ) => v - a.aabbMin[ i ] ) );
	return corners.every( ( d ) => Math.abs( d ) <= 1e-4 * Math.max( diagonal, 1 ) );
}

/** The user said no to replacing the open file: nothing was changed. */
class Declined extends Error {
	constructor( message ) {
		super( message );
		this.declined = true;
	}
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
		/** Scan points farther than this from the CAD are grey (the legend says so), mm. */
		this.deviationCutoffMm = DEVIATION_CUTOFF_MM;
		this.client = new WeldpathClient();
		this.timings = {};
		this.tagSequence = 0;
		this.viewer = new Viewer( document.getElementById( 'viewport' ), model, {
			onTap: ( ray ) => this.tapped( ray ),
			onPick: ( index ) => this.picked( index ),
			onPoseEdited: ( pose ) => model.history.execute( new SetPoseCommand( model, pose ) ),
			onBaseEdited: ( rowMajor ) => this.robotPanel.setBase( rowMajor ),
		} );
		this.panels = new Panels( model, this );
		this.seamsPanel = new SeamsPanel( model, this );
		this.robotPanel = new RobotPanel( model, this );
		this.seamSequence = 0;
		model.signals.seamsChanged.add( () => this.retagSeams() );
		model.signals.cadChanged.add( () => this.retagSeams() );
		model.signals.scanChanged.add( () => this.retagSeams() );
		model.reopen = ( kind, state ) => this.reopen( kind, state );
		this.stripes = new StripePanel( model );
		model.signals.clicksChanged.add( () => this.retag() );
		// Leaving Place by three points before its six taps: said, the part stays where it was.
		this.threeActive = false;
		model.signals.toolChanged.add( ( tool ) => {
			if ( this.threeActive && tool !== 'three' && ! this.threeDone ) model.message( Strings.threeCancelled );
			this.threeActive = tool === 'three';
			this.threeDone = false;
		} );
		model.signals.configChanged.add( ( config ) => this.pushConfig( config ) );
		this.client.addEventListener( 'fatal', ( e ) => model.message( Strings.fatal( e.detail ), 'error' ) );
		// A crashed core: a new worker, the job (files, settings) reopened in it by replay().
		this.client.replay = ( core ) => this.replay( core );
		this.client.addEventListener( 'restarting', () => model.message( Strings.restarting ) );
		this.client.addEventListener( 'restarted', ( e ) => this.recovered( e.detail ) );

		this.store = new JobStore();
		this.store.addEventListener( 'statusChanged', () => this.storageChanged() );
		this.autosave = new Autosave( model, this.store, { snapshot: () => this.snapshot(), files: () => this.jobFiles() } );
		this.pending = null; // a restored job waiting for files the device could not keep
		// One editing tab per job (tabs.js): a second tab is read-only until it takes over.
		this.tabs = new TabGuard();
		this.tabs.onRelease = () => this.autosave.settle();
		this.tabs.addEventListener( 'roleChanged', ( e ) => this.roleChanged( e.detail ) );
		this.tabs.addEventListener( 'readerOpened', () => model.message( Strings.tabOtherOpened ) );
		model.refusedEdit = () => model.message( Strings.readOnlyEdit, 'error' );
		// A file intake.js cannot tell (it is left out): said as an error.
		this.unknownFile = ( message ) => model.message( message, 'error', 'files' );
	}

	/** The job's state record for the autosave. While a restored job waits for a file the
	 * device could not keep, the saved record stays the one that names it. */
	snapshot() {
		if ( this.pending ) {
			const { weldpath_autosave: _, savedAt: __, ...state } = this.pending;
			return { ...state, keepFiles: state.files };
		}
		return this.model.toJSON();
	}

	/** The open job's files, as the autosave keeps them. */
	jobFiles() {
		const m = this.model;
		return {
			cad: m.cad ? { name: m.cad.source.name, sha256: m.cad.sha256, blob: m.cad.source.blob, beside: m.cad.source.beside } : null,
			// A stripe image's calibration and pose are part of the scan: the same image under
			// another pose is another scan (the core's sha256 is of the image alone, as the CLI's).
			scans: m.scan ? {
				sha256: m.scan.sha256, items: m.scan.sources,
				id: [ m.scan.sha256, ...m.scan.sources.flatMap( ( s ) => s.calibration ? [ s.calibration.text, s.pose.text ] : [] ) ].join( '\n' ),
			} : null,
			job: m.jobSource,
		};
	}

	/** The autosave's state for the page; a refusal or a full disk is said once, as an error. */
	storageChanged() {
		const { status, unsaved, persisted, error } = this.store;
		const before = this.model.storage.status;
		this.model.setStorage( { status, unsaved, persisted } );
		if ( status === before ) return;
		if ( status === 'refused' ) this.model.message( Strings.storageRefused, 'error' );
		else if ( status === 'full' ) this.model.message( Strings.storageFull( unsaved ), 'error' );
		else if ( status === 'error' ) this.model.message( Strings.storageError( error?.message ?? String( error ) ), 'error' );
	}

	/** Runs an action, showing its error to the user (once); `step` names what it does
	 * ('files', 'points', 'visibility', 'register', 'export'): its error stands until that step
	 * succeeds (Model.stepDone). */
	async guard( action, step = null ) {
		try {
			const result = await action();
			if ( step ) this.model.stepDone( step );
			return result;
		} catch ( error ) {
			this.model.lastError = error.message;
			if ( error.cancelled ) this.model.message( Strings.cancelled );
			else if ( error.declined ) this.model.message( error.message );
			else this.model.message( error.message, 'error', step );
			return undefined;
		}
	}

	async start() {
		const params = new URLSearchParams( location.search );
		const [ , opened, role ] = await Promise.all( [ this.client.ready, this.store.open(), this.tabs.start() ] );
		this.model.seamDefaults = await this.client.defaultSeamConfig();
		await this.robotPanel.start();
		this.model.setConfig( await this.client.defaultConfig() );
		const saved = opened && params.get( 'restore' ) !== '0' ? await this.store.load().catch( () => null ) : null;
		if ( saved ) {
			await this.restore( saved );
		} else if ( params.get( 'sample' ) !== '0' ) {
			await this.openSample();
		}
		// A read-only tab saves nothing: the job is the editing tab's.
		if ( role === 'editor' ) this.autosave.resume();
		// Said again now that the job is open: the user must not miss that it is not kept.
		if ( this.store.status === 'refused' ) this.model.message( Strings.storageRefused, 'error' );
		document.documentElement.dataset.started = 'yes';
		// Offline use on the shop floor: the service worker caches the app shell (same origin),
		// once the job is open so that it does not compete with it.
		if ( 'serviceWorker' in navigator && params.get( 'offline' ) !== '0' ) {
			navigator.serviceWorker.register( './sw.js' ).catch( () => {} );
		}
	}

	/** Reopens the job saved on this device: its settings, its files through the usual open
	 * path, then its view, placement, points, selection and undo history exactly. A file the
	 * device could not keep is asked for; the rest waits for it (see openSet). */
	async restore( saved ) {
		const m = this.model;
		const state = saved.state;
		this.autosave.knowStored( { cad: saved.cad && state.files?.cad, scans: saved.scans.length ? state.files?.scan : null, job: saved.job } );
		const missing = [];
		if ( state.files?.cad && ! saved.cad ) missing.push( state.files.cad.name );
		if ( state.files?.scan && ! saved.scans.length ) missing.push( ...state.files.scan.names );
		const ok = await this.guard( async () => {
			m.setConfig( await this.client.setConfig( state.config ) );
			await this.openSet( { cad: saved.cad, scans: saved.scans } );
			m.jobSource = saved.job;
			if ( missing.length ) {
				this.pending = state;
				return true;
			}
			this.applyState( state );
			await this.tagged;
			await this.restoreResult( state );
			return true;
		} );
		if ( ! ok ) {
			// The saved job stays on the device until the user changes something.
			m.message( Strings.restoreFailed( m.lastError ), 'error' );
			return;
		}
		document.documentElement.dataset.restored = missing.length ? 'partly' : 'yes';
		if ( missing.length ) m.message( Strings.restoreMissing( missing ), 'error' );
		else if ( m.cad || m.scan ) m.message( Strings.restored );
	}

	/** A saved job's view, placement, points, selection and undo history, as they were. */
	applyState( state ) {
		const m = this.model;
		this.pending = null;
		m.jobView = state.jobView ?? null;
		if ( state.view ) m.setView( state.view );
		m.setPose( state.pose ?? IDENTITY.slice() );
		m.setSeams( state.seams ?? [] );
		m.setClicks( state.clicks ?? [], state.selected ?? - 1 );
		m.history.fromJSON( state.history, ( json ) => commandFromJSON( m, json ) );
		m.setRestored( { verdict: state.verdict ?? null } );
	}

	/** The verdict kept with a restored job, taken back by the core when the job's files,
	 * settings, points and placement are the ones it was made from (Session.restoreResult):
	 * then it is shown and the exports give the files it recorded, byte for byte. */
	async restoreResult( state ) {
		const m = this.model;
		if ( ! state.result ) return;
		try {
			const verdict = await this.client.restoreResult( state.result, m.planPoints, m.pose );
			m.setVerdict( { ...verdict, restored: true } );
			m.setResult( state.result );
		} catch ( error ) {
			m.message( Strings.resultNotRestored( error.message ), 'error' );
		}
	}

	/** This tab became the job's editor or a reader (tabs.js). A tab that gave the job away
	 * saves what it had first; a reader saves nothing and refuses edits. */
	roleChanged( { role, released = false } ) {
		const m = this.model;
		m.setReadOnly( role === 'reader', released ? 'released' : null );
		document.documentElement.dataset.tab = role;
		if ( role === 'reader' ) {
			if ( m.tool !== 'none' ) m.setTool( 'none' );
			// Taken without asking (a steal): what was due is still written.
			if ( released && ! this.tabs.release ) this.autosave.settle();
		}
	}

	/** "Take over here": the editing tab saves and lets go; this tab reloads the job. */
	async takeOver() {
		this.model.message( Strings.takingOver );
		document.getElementById( 'take-over' ).disabled = true;
		await this.tabs.takeOver();
	}

	/** An edit from a read-only tab is refused, and said. */
	refused() {
		if ( ! this.model.readOnly ) return false;
		this.model.refusedEdit();
		return true;
	}

	/** The sample job; with `stripes`, its scan is the sample stripe image of the
	 * structured-light scanner (with its calibration and pose) instead of the point cloud. */
	async openSample( { stripes = false } = {} ) {
		this.model.message( Strings.loading );
		const fetchBlob = async ( name ) => {
			const response = await fetch( `./sample/${name}` );
			if ( ! response.ok ) throw new Error( Strings.sampleMissing( name, response.status ) );
			return { blob: await response.blob(), name };
		};
		await this.guard( async () => {
			const [ cad, job ] = await Promise.all( [ fetchBlob( 'tjoint.stl' ), fetchBlob( 'job.json' ) ] );
			let scan;
			if ( stripes ) {
				const [ image, calibration, pose ] = await Promise.all( [ fetchBlob( 'stripes.png' ), fetchBlob( 'scanner-calibration.json' ), fetchBlob( 'scanner-pose.json' ) ] );
				scan = { ...image, calibration, pose };
			} else {
				scan = await fetchBlob( 'scan.ply' );
			}
			await this.openSet( { cad, scans: [ scan ], job } );
			await this.tagged;
			this.timings.sampleShownMs = performance.now();
			performance.mark( 'weldpath:sample-shown' );
			document.documentElement.dataset.sample = stripes ? 'stripes' : 'shown';
			this.model.message( stripes ? Strings.sampleStripesShown : Strings.sampleShown );
		} );
	}

	/** "Open sample" (the sample job replaces the open one; asked first if it has points). */
	async openSampleAction( options ) {
		if ( this.refused() ) return;
		if ( this.model.hasPoints && ! confirm( Strings.confirmReplace ) ) return;
		await this.openSample( options );
	}

	/** "New job": no files, no points, default settings; the saved job is forgotten. */
	async newJob() {
		const m = this.model;
		if ( this.refused() ) return;
		if ( m.hasPoints && ! confirm( Strings.confirmReplace ) ) return;
		await this.guard( async () => {
			await this.client.clearCad();
			await this.client.clearScan();
			m.setConfig( await this.client.setConfig( await this.client.defaultConfig() ) );
			this.pending = null;
			m.jobSource = null;
			m.jobView = null;
			m.setCad( null );
			m.setScan( null );
			m.setTagged( null );
			m.setPose( IDENTITY.slice() );
			m.setSeams( [] );
			m.setClicks( [], - 1 );
			m.history.clear();
			m.setView( null );
			m.forgetCleared();
			this.autosave.forget();
			await this.store.clear().catch( () => {} );
			m.message( Strings.newJobDone );
		} );
	}

	/** Reopens the model's job (settings, CAD, scan patches) in a core that lost it: a new
	 * worker after a crash, or a session left half-changed by a file that failed to load. */
	async replay( core ) {
		const m = this.model;
		if ( m.config ) await core.setConfig( m.config );
		if ( m.cad ) await core.loadCad( await m.cad.source.blob.arrayBuffer(), m.cad.source.name, m.config.units.cad, await besideOf( m.cad.source ) );
		else await core.clearCad();
		if ( m.scan ) {
			const patches = await Promise.all( m.scan.sources.map( ( s ) => patchOf( s ) ) );
			await core.replaceScans( patches, m.config.units.scan );
		} else {
			await core.clearScan();
		}
	}

	/** After a restart: the new core has the files and settings but no visibility or verdict. */
	recovered( { reason, replayError } ) {
		const m = this.model;
		m.setVisibility( null );
		m.setBusy( null );
		this.retag();
		if ( replayError ) m.message( Strings.restartedWithoutJob( reason, replayError.message ), 'error' );
		else m.message( Strings.restarted( reason ), 'error' );
	}

	// ---- files ----

	openCad( blob, name ) {
		if ( this.refused() ) return undefined;
		return this.guard( () => this.openSet( { cad: { blob, name } } ), 'files' );
	}

	/** Several files chosen with the CAD input: a .gltf with the files its buffers and images
	 * name (a .bin, textures), which go with it; anything else is told and left out. */
	openCadFiles( files ) {
		return this.guard( async () => {
			const set = await sortFiles( files, { jobs: true, onUnknownFile: this.unknownFile } );
			const others = [ ...set.scans, ...( set.job ? [ set.job ] : [] ) ];
			for ( const other of others ) this.unknownFile( Strings.notCad( other.name ) );
			if ( set.cad ) await this.openSet( { cad: set.cad } );
		}, 'files' );
	}

	/** Files chosen with the Scan input: scan patches, or stripe images with their scanner
	 * calibration and pose. */
	openScans( files ) {
		if ( this.refused() ) return undefined;
		return this.guard( async () => {
			const set = await sortFiles( files, { jobs: false, onUnknownFile: this.unknownFile } );
			if ( set ) await this.openSet( set );
		}, 'files' );
	}

	openJob( blob, name ) {
		if ( this.refused() ) return undefined;
		return this.guard( () => this.openSet( { job: { blob, name } } ), 'files' );
	}

	/** Dropped files, sorted by extension (STL/OBJ/glTF a CAD model, PLY/XYZ/E57/PCD/... scan
	 * patches, PNG stripe images) and, for JSON, by content (a scanner calibration, a scanner
	 * pose, else a job). */
	openDropped( files ) {
		if ( this.refused() ) return undefined;
		return this.guard( async () => {
			const set = await sortFiles( files, { jobs: true, onUnknownFile: this.unknownFile } );
			if ( set ) await this.openSet( set );
		}, 'files' );
	}

	/** Opens a job, a CAD model and scan patches (any of them), the job's settings first so the
	 * files load in its units, its view, placement and clicks last.
	 *
	 * All or nothing: the core reads every file before the model changes, so a file that cannot
	 * be read leaves the open job (its files, points, placement, settings, verdict, and the copy
	 * saved on the device) as it was; the core's own state is put back if a step had changed it.
	 *
	 * No silent loss: a CAD model that is not the open part, while points are open, and a scan
	 * while a verdict stands, are read aside first and the user is asked (unless `ask` is false,
	 * or a job comes with its own points); a no changes nothing. The replacement is one undo
	 * step (ReplaceFileCommand). `restoring` ({clicks, selected}): a file put back by that undo
	 * or redo, with its points. */
	async openSet( { cad = null, scans = [], job = null }, { ask = true, restoring = null } = {} ) {
		const m = this.model;
		const before = { cad: m.cad, scan: m.scan, clicks: m.clicks, seams: m.seams, selected: m.selected };
		let keepPoints = false;
		const old = { config: m.config };
		const touched = { config: false, files: false };
		const onProgress = ( p ) => m.setProgress( p );
		m.setBusy( 'load' );
		try {
			let parsed = null;
			let config = m.config;
			if ( job ) {
				const text = await job.blob.text();
				touched.config = true;
				parsed = await this.client.parseJob( text, job.name );
				config = parsed.config;
				if ( ! cad && m.cad && old.config.units.cad !== config.units.cad ) cad = m.cad.source;
				if ( scans.length === 0 && m.scan && old.config.units.scan !== config.units.scan ) scans = m.scan.sources;
			}
			let cadInfo = null;
			if ( cad ) {
				const bytes = await readFile( cad.blob, cad.name, onProgress );
				const beside = await besideOf( cad );
				if ( ask && ! restoring && ! parsed && m.hasPoints ) {
					// Read aside first: a bad file is said as an error, before anything is asked.
					const probe = await this.client.probeCad( bytes, cad.name, config.units.cad, beside );
					keepPoints = Boolean( m.cad ) && ( probe.sha256 === m.cad.sha256 || samePart( probe, m.cad ) );
					if ( ! keepPoints && ! confirm( Strings.confirmReplaceCad( cad.name, ( m.cad ?? m.scan ).name, m.clicks.length, m.seams.length ) ) ) {
						throw new Declined( Strings.keptJob( cad.name ) );
					}
				}
				cadInfo = await this.client.loadCad( bytes, cad.name, config.units.cad, beside );
				touched.files = true;
				cadInfo.source = cad.beside?.length ? { blob: cad.blob, name: cad.name, beside: cad.beside } : { blob: cad.blob, name: cad.name };
				m.setProgress( null );
			}
			let scanInfo = null;
			if ( scans.length ) {
				const patches = [];
				for ( const source of scans ) patches.push( await patchOf( source, onProgress ) );
				// A verdict to lose: the new patches are read aside, then the user is asked.
				const asking = ask && ! restoring && ! parsed && Boolean( m.scan && m.verdict );
				if ( asking ) {
					await this.client.probeScans( patches, config.units.scan );
					const names = scans.map( ( s ) => s.name ).join( ', ' );
					if ( ! confirm( Strings.confirmReplaceScan( names ) ) ) throw new Declined( Strings.keptJob( names ) );
				}
				// With a verdict to lose, the new patches are read in a scratch session first.
				const check = ! asking && Boolean( m.scan && ( m.verdict || m.visibility ) && ! touched.files );
				try {
					scanInfo = await this.client.replaceScans( patches, config.units.scan, { check } );
				} catch ( error ) {
					if ( error.sessionChanged !== false ) touched.files = true;
					throw error;
				}
				touched.files = true;
				scanInfo.sources = scans.map( ( source, i ) => scanSource( source, patches[ i ] ) );
				m.setProgress( null );
			}

			// Every file was read: the job changes now.
			if ( parsed ) m.setConfig( parsed.config );
			if ( cadInfo ) this.setCad( cadInfo, { keepPoints: Boolean( parsed ) || Boolean( restoring ) || keepPoints } );
			if ( scanInfo ) {
				m.setScan( scanInfo );
				if ( ! m.cad ) this.retag();
			}
			if ( restoring ) {
				m.setSeams( ( restoring.seams ?? [] ).slice() );
				m.setClicks( restoring.clicks.slice(), restoring.selected );
			}
			// A file replaced by the user is one undo step (the points as they were with it).
			const replaced = [];
			if ( ! parsed && ! restoring && ask ) {
				const state = ( sources ) => ( { sources, clicks: before.clicks, seams: before.seams, selected: before.selected } );
				const now = ( sources ) => ( { sources, clicks: m.clicks.slice(), seams: m.seams.slice(), selected: m.selected } );
				if ( cadInfo && ( before.cad || before.clicks.length || before.seams.length ) && cadInfo.sha256 !== before.cad?.sha256 ) {
					m.history.record( new ReplaceFileCommand( m, 'cad', state( before.cad ? [ before.cad.source ] : [] ), now( [ cadInfo.source ] ) ) );
					const old = ( before.cad ?? before.scan )?.name;
					if ( keepPoints ) replaced.push( Strings.sameCadKept( cadInfo.name, old ) );
					else if ( before.clicks.length || before.seams.length ) replaced.push( Strings.replacedCad( cadInfo.name, old ) );
					else replaced.push( Strings.replacedFile( cadInfo.name, old ) );
				}
				if ( scanInfo && before.scan && scanInfo.sha256 !== before.scan.sha256 ) {
					m.history.record( new ReplaceFileCommand( m, 'scan', state( before.scan.sources ), now( scanInfo.sources ) ) );
					replaced.push( Strings.replacedFile( scanInfo.name, before.scan.name ) );
				}
			}
			if ( parsed ) {
				m.jobSource = { blob: job.blob, name: job.name };
				this.applyJob( parsed );
			} else if ( ! m.view ) {
				this.fitView();
			}
			const names = [ cadInfo?.name, scanInfo?.name, parsed && job.name ].filter( Boolean );
			const warnings = [ ...( cadInfo?.warnings ?? [] ), ...( scanInfo?.warnings ?? [] ) ];
			if ( names.length && warnings.length ) m.message( Strings.loadedWithWarnings( names.join( ', ' ), warnings ), 'warning' );
			else if ( replaced.length ) m.message( replaced.join( ' ' ) );
			else if ( names.length ) m.message( Strings.loaded( names.join( ', ' ) ) );
			this.resumePending( { cadInfo, scanInfo, parsed } );
		} catch ( error ) {
			// After a crash the restarted core gets the model's job anyway.
			if ( ! error.fatal ) await this.putCoreBack( old, touched );
			throw error;
		} finally {
			m.setProgress( null );
			m.setBusy( null );
		}
	}

	/** After a failed open: the core gets the model's job back (the model was not changed). */
	async putCoreBack( old, touched ) {
		try {
			if ( touched.files ) {
				await this.replay( this.client );
				// The core re-read the files: its visibility and verdict are gone.
				this.model.setVisibility( null );
			} else if ( touched.config && old.config ) {
				await this.client.setConfig( old.config );
			}
		} catch {
			// A crash restarts the core with the model's job anyway.
		}
	}

	/** A CAD model read by the core becomes the job's: a new file starts a new path (unless a
	 * job brings its clicks), the same file keeps it. */
	setCad( info, { keepPoints = false } = {} ) {
		const m = this.model;
		const sameFile = m.cad && m.cad.sha256 === info.sha256;
		m.setCad( info );
		if ( ! keepPoints && ! sameFile ) {
			// Undoable: openSet records the replacement (ReplaceFileCommand) with these points
			// and seams (a followed seam's taps are on the part it was followed on).
			m.setSeams( [] );
			m.setClicks( [], - 1 );
		} else {
			this.retag();
		}
	}

	/** Puts a replaced file back (undo) or again (redo) with its points: `state` is
	 * {sources, clicks, seams, selected} (no sources: no CAD model). */
	async reopen( kind, state ) {
		const m = this.model;
		await this.guard( async () => {
			if ( kind === 'cad' && state.sources.length === 0 ) {
				await this.client.clearCad();
				m.setCad( null );
				m.setSeams( ( state.seams ?? [] ).slice() );
				m.setClicks( state.clicks.slice(), state.selected );
				return;
			}
			const set = kind === 'cad' ? { cad: state.sources[ 0 ] } : { scans: state.sources };
			await this.openSet( set, { ask: false, restoring: state } );
		}, 'files' );
	}

	/** A restored job whose files the device could not keep goes on once the user has opened
	 * the same files again (same sha256). */
	resumePending( opened ) {
		const p = this.pending;
		const m = this.model;
		if ( ! p ) return;
		// Other files or another job: the user has moved on; the waiting job is dropped.
		const other = ( opened.cadInfo && opened.cadInfo.sha256 !== p.files?.cad?.sha256 ) ||
			( opened.scanInfo && opened.scanInfo.sha256 !== p.files?.scan?.sha256 ) || opened.parsed;
		if ( other ) {
			this.pending = null;
			return;
		}
		const cadOk = ! p.files?.cad || m.cad?.sha256 === p.files.cad.sha256;
		const scanOk = ! p.files?.scan || m.scan?.sha256 === p.files.scan.sha256;
		if ( ! cadOk || ! scanOk ) return;
		if ( p.config ) m.setConfig( p.config );
		this.applyState( p );
		this.restoreResult( p );
		document.documentElement.dataset.restored = 'yes';
		m.message( Strings.restored );
	}

	/** A job's view, placement and clicks, as if the user had set them (a fresh history). */
	applyJob( job ) {
		const m = this.model;
		m.jobView = job.view ?? null;
		if ( job.view ) m.setView( job.view );
		else this.fitView();
		m.setPose( job.initial_pose ? transpose16( job.initial_pose ) : IDENTITY.slice() );
		m.setSeams( job.seams ?? [] );
		m.setClicks( job.clicks ?? [], - 1 );
		m.history.clear();
	}

	async setUnits( kind, units ) {
		const m = this.model;
		if ( this.refused() ) return;
		const old = m.config;
		const ok = await this.guard( async () => {
			const config = { ...m.config, units: { ...m.config.units, [ kind ]: units } };
			m.setConfig( await this.client.setConfig( config ) );
			// The same files in other units: nothing to ask, nothing to undo but the setting.
			if ( kind === 'cad' && m.cad ) await this.openSet( { cad: m.cad.source }, { ask: false } );
			if ( kind === 'scan' && m.scan ) await this.openSet( { scans: m.scan.sources }, { ask: false } );
			return true;
		} );
		// The files did not read in those units: the settings go back with them.
		if ( ! ok && m.config !== old ) m.setConfig( await this.client.setConfig( old ).catch( () => old ) );
	}

	async pushConfig( config ) {
		const m = this.model;
		await this.guard( async () => {
			await this.client.setConfig( config );
			// The step and the fit radius change the seams' points: tagged again under these.
			if ( m.seams.length ) this.retagSeams();
			if ( ! m.verdict || m.busy !== null ) return;
			// A restored verdict has nothing behind it to evaluate again: other settings clear it.
			if ( m.verdict.restored ) return m.invalidate( 'settings' );
			m.setVerdict( await this.client.reevaluate() );
			m.setResult( await this.client.result() );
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
					m.message( error.message, 'error', 'points' );
				}
			}
		} )();
		return this.tagged;
	}

	/** Tags the seams for display (after every change of them, or of the CAD): their points,
	 * torch frames and faces, from the core (Session.tagSeams). */
	retagSeams() {
		const m = this.model;
		const sequence = ++ this.seamSequence;
		this.seamsTaggedDone = ( async () => {
			if ( ( ! m.cad && ! m.scan ) || m.seams.length === 0 ) {
				m.setSeamsTagged( null );
				return;
			}
			try {
				const tagged = await this.client.tagSeams( m.seams );
				if ( sequence === this.seamSequence ) m.setSeamsTagged( tagged );
			} catch ( error ) {
				if ( sequence === this.seamSequence ) {
					m.setSeamsTagged( null );
					m.message( error.message, 'error', 'points' );
				}
			}
		} )();
		return this.seamsTaggedDone;
	}

	/** Whether the core accepts `seams` (names, angles, edges): said as an error if not. */
	async checkSeams( seams ) {
		const m = this.model;
		if ( ! m.cad && ! m.scan ) {
			m.message( Strings.seamsNeedCad, 'error', 'points' );
			return false;
		}
		try {
			await this.client.tagSeams( seams );
			m.stepDone( 'points' );
			return true;
		} catch ( error ) {
			m.message( error.message, 'error', 'points' );
			return false;
		}
	}

	/** A tap with Follow edge on (CAD frame; robot frame online, on the scan): the first is
	 * the seam's start, the second its end; the core follows the edge (online: the scanned
	 * corner) between them, and the seam is added (one undo step). A
	 * seam the core does not find is said, and the job stays as it was. */
	async followTap( click ) {
		const m = this.model;
		if ( ! m.seamStart ) {
			m.setSeamStart( click );
			m.message( Strings.seamStartTapped );
			return;
		}
		const start = m.seamStart;
		const name = this.seamsPanel.freshName();
		const torch = { travel_angle_deg: 10, roll_deg: 0 };
		let seam;
		try {
			seam = await this.client.followEdge( name, start, click, torch );
		} catch ( error ) {
			m.setSeamStart( null );
			m.message( error.message, 'error', 'points' );
			return;
		}
		m.setTool( 'none' );
		m.history.execute( new SetSeamsCommand( m, [ ...m.seams, { name, follow: [ start, click ], torch } ], 'Add seam' ) );
		m.stepDone( 'points' );
		m.message( Strings.seamFollowed( name, seam ) );
	}

	/** A tap with "Add points" on: the camera ray (robot frame) into the CAD's frame (through
	 * the inverse of its placement), checked by the core, added as a command. */
	async tapped( rayInRobot ) {
		const m = this.model;
		if ( m.tool === 'three' ) return this.threeTap( rayInRobot );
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
		if ( m.tool === 'follow' ) return this.followTap( click );
		const retap = m.tool === 'retap';
		if ( retap && m.selected < 0 ) return m.message( Strings.selectFirst, 'error', 'points' );
		const index = m.selected;
		const clicks = m.clicks.slice();
		if ( retap ) clicks[ index ] = click;
		else clicks.push( click );
		try {
			await this.client.tag( clicks );
		} catch ( error ) {
			m.message( /does not hit/.test( error.message ) ? Strings.tapMissed : error.message, 'error', 'points' );
			return;
		}
		m.history.execute( retap ? new ReplacePointCommand( m, index, click ) : new AddPointCommand( m, click ) );
		m.stepDone( 'points' );
		// Move point moves one point, then ends: the next tap cannot move it again.
		if ( retap ) {
			m.setTool( 'none' );
			m.message( Strings.pointMoved( index ) );
		}
	}

	/** A tap on a point's marker: that point is selected, whatever the mode (a tap on a marker
	 * never moves or adds a point). */
	picked( index ) {
		const m = this.model;
		m.select( index );
		if ( m.tool === 'retap' ) m.message( Strings.retapHint( index ) );
		else m.message( Strings.pointSelected( index ) );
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
		if ( ! m.cad ) return m.message( Strings.needCad, 'error', 'visibility' );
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
		}, 'visibility' );
	}

	async register() {
		const m = this.model;
		if ( ! m.scan ) return m.message( Strings.needScan, 'error', 'register' );
		if ( ! m.hasPoints ) return m.message( Strings.needPoints, 'error', 'register' );
		if ( m.placementChoice ) return m.message( Strings.whyChoosePlacement, 'error', 'register' );
		if ( m.mode === 'online' ) {
			// Online: followed seams run along the scanned corners between their taps.
			return this.guard( async () => {
				m.setVerdict( await this.client.planOnline( m.planPoints ) );
				m.setResult( await this.client.result() );
				this.panels.showVerdictSection();
			}, 'register' );
		}
		if ( ! m.visibilityIsCurrent( this.visibilityView() ) ) await this.computeVisibility();
		if ( ! m.visibility ) return;
		return this.guard( async () => {
			m.setBusy( 'register' );
			m.setProgress( null );
			const t0 = performance.now();
			const frames0 = this.viewer.frames;
			try {
				const verdict = await this.client.register( m.planPoints, m.pose, ( p ) => m.setProgress( p ) );
				const ms = performance.now() - t0;
				this.timings.register = { ms, iterations: verdict.iterations, frames: this.viewer.frames - frames0, fps: ( this.viewer.frames - frames0 ) / ( ms / 1000 ) };
				const result = await this.client.result();
				const rangeMm = Math.max( 0.2, 2 * m.config.thresholds.global_mm );
				const values = await this.client.scanDeviations( DEVIATION_CUTOFF_MM );
				// All at once: the verdict appears with its colours, and the page is idle again.
				m.setProgress( null );
				m.setVerdict( verdict );
				m.setResult( result );
				m.setDeviations( { values, rangeMm } );
				m.setBusy( null );
				// The verdict where the eye is: the banner in the view, and the panel scrolled to it.
				this.panels.showVerdictSection();
			} finally {
				m.setProgress( null );
				m.setBusy( null );
			}
		}, 'register' );
	}

	cancelRegistration() {
		this.client.cancel();
	}

	// ---- placement without an initial pose (issue 17) ----

	/** Place automatically: the core places the CAD on the scan from the job's view, one
	 * candidate at a time (progress, Cancel). Placed: the CAD moves there as a placement typed in
	 * would (one undo step, autosaved). Ambiguous: the user chooses (showPlacementChoice);
	 * nothing is registered meanwhile. A scan that shows too little, or another part: the
	 * core's message, naming what to scan. */
	async placeAutomatically() {
		const m = this.model;
		if ( ! m.cad || ! m.scan ) return m.message( Strings.whyNeedCadAndScan, 'error', 'place' );
		if ( m.tool !== 'none' ) m.setTool( 'none' );
		if ( m.placementChoice ) m.setPlacementChoice( null );
		await this.guard( async () => {
			m.setBusy( 'place' );
			m.setProgress( null );
			const t0 = performance.now();
			let placed;
			try {
				placed = await this.client.place( m.planPoints, this.visibilityView(), ( p ) => m.setProgress( p ) );
			} catch ( error ) {
				if ( ! error.cancelled ) throw error;
				m.message( Strings.placeCancelled );
				return;
			} finally {
				m.setProgress( null );
				m.setBusy( null );
			}
			this.timings.place = { ms: performance.now() - t0, candidates: placed.candidates };
			if ( placed.result === 'placed' ) {
				m.history.execute( new SetPoseCommand( m, placed.robotFromCad.slice() ) );
				m.message( Strings.placed( placed ) );
				return;
			}
			const { competing, result: _, candidates: __, ...best } = placed;
			m.setPlacementChoice( { placements: [ best, ...competing ], previewed: 0 } );
			m.message( Strings.ambiguous( 1 + competing.length ) );
		}, 'place' );
	}

	/** The user chose placement `index` of the choice: the CAD moves there (one undo step). */
	usePlacement( index ) {
		const m = this.model;
		const p = m.placementChoice?.placements[ index ];
		if ( ! p ) return;
		m.history.execute( new SetPoseCommand( m, p.robotFromCad.slice() ) );
		m.message( Strings.placementChosen( index, p ) );
	}

	/** The choice closed without one: the part stays where it was. */
	dismissPlacementChoice() {
		if ( ! this.model.placementChoice ) return;
		this.model.setPlacementChoice( null );
		this.model.message( Strings.chooseDismissed );
	}

	/** Place by three points on (three taps on the CAD, then the three matching taps on the
	 * scan) or off. */
	placeByThreePoints( on ) {
		const m = this.model;
		if ( m.placementChoice ) m.setPlacementChoice( null );
		m.setTool( on ? 'three' : 'none' );
	}

	/** A tap of Place by three points: on the CAD (its ray into the CAD frame, checked by the
	 * core), then on the scan (robot frame); after the sixth the core places the part
	 * (Session.placeByPoints) and the CAD moves there as a typed placement would. */
	async threeTap( rayInRobot ) {
		const m = this.model;
		const t = m.threePoints;
		if ( t.cad.length < 3 ) {
			const cadFromRobot = new THREE.Matrix4().fromArray( m.displayPose ).invert();
			const origin = new THREE.Vector3().fromArray( rayInRobot.origin ).applyMatrix4( cadFromRobot );
			const direction = new THREE.Vector3().fromArray( rayInRobot.direction ).transformDirection( cadFromRobot );
			const click = { origin: origin.toArray(), direction: direction.toArray() };
			try {
				await this.client.tag( [ click ] );
			} catch ( error ) {
				m.message( /does not hit/.test( error.message ) ? Strings.tapMissed : error.message, 'error', 'place' );
				return;
			}
			if ( m.threePoints !== t ) return;
			t.cad.push( click );
		} else {
			t.scan.push( rayInRobot );
		}
		this.panels.showStep();
		if ( t.scan.length < 3 ) return;
		await this.guard( async () => {
			m.setBusy( 'three' );
			try {
				const placed = await this.client.placeByPoints( t.cad, t.scan, this.visibilityView() );
				this.threeDone = true;
				m.setTool( 'none' );
				m.history.execute( new SetPoseCommand( m, placed.robotFromCad.slice() ) );
				m.message( Strings.threePlaced( placed ) );
			} finally {
				m.setBusy( null );
				// Refused: tap the three scan points again.
				if ( m.threePoints === t ) {
					t.scan.length = 0;
					this.panels.showStep();
				}
			}
		}, 'place' );
	}

	// ---- output ----

	/** The downloads' name stem: the CAD's (or scan's) file name, made safe (names.js). */
	baseName() {
		const m = this.model;
		return safeStem( ( m.cad ?? m.scan )?.name ?? '' );
	}

	/** A download of `text` as `name` (the Robot panel's programs). */
	downloadText( text, name, type ) {
		download( text, name, type );
	}

	async exportXml() {
		await this.guard( async () => {
			const name = `${this.baseName()}.xml`;
			download( await this.client.exportXml(), name, 'application/xml' );
			this.model.message( Strings.exported( name ) );
		}, 'export' );
	}

	async exportRapid() {
		await this.guard( async () => {
			const name = `${this.baseName()}.mod`;
			download( await this.client.exportRapid(), name, 'text/plain' );
			this.model.message( Strings.exported( name ) );
		}, 'export' );
	}

	/** The job the CLI takes with --job: clicks or seams (CAD frame), the current view (robot
	 * frame), the current placement before registration (row-major) and the settings. */
	jobObject() {
		const m = this.model;
		const seams = m.jobSeams();
		return {
			weldpath_job: 1,
			...( seams ? { seams } : { clicks: m.clicks } ),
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
		}, 'export' );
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

	/** Where a point of the CAD frame is on screen (client pixels), the part as displayed. */
	screenOfCad( point ) {
		return this.viewer.screenOf( point );
	}

	/** Where the weld point p2 of point `i` is on screen (client pixels). */
	screenOfPoint( i ) {
		const p = this.model.tagged?.points[ i ];
		return p ? this.viewer.screenOf( p.p2 ) : null;
	}
}

// The page's labels first: the page is shown with them (strings.js).
applyStrings( document );
const app = new App();
window.weldpath = app;
app.start();
