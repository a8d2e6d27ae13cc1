// The page's one model (the three.js editor's Editor): the loaded files as the core reported
// them, the path (clicks), the part's placement, the camera view, the settings, visibility,
// registration progress and the verdict, with named signals and the undo history.
//
// Frames: the scene's world is the robot frame (the scan's). Clicks are rays in CAD
// coordinates (robot coordinates in online mode, with no CAD). Poses are robot_from_cad as 16
// numbers column-major (three.js order); job files store them row-major.

import { createSignals } from './signals.js';
import { History } from './history.js';

export const IDENTITY = [ 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1 ];

/** Row-major 16 numbers from column-major and back (a transpose either way). */
export function transpose16( m ) {
	const out = new Array( 16 );
	for ( let r = 0; r < 4; r ++ ) for ( let c = 0; c < 4; c ++ ) out[ r * 4 + c ] = m[ c * 4 + r ];
	return out;
}

function sameNumbers( a, b ) {
	if ( a === b ) return true;
	if ( ! a || ! b || a.length !== b.length ) return false;
	for ( let i = 0; i < a.length; i ++ ) if ( a[ i ] !== b[ i ] ) return false;
	return true;
}

export function sameView( a, b ) {
	if ( ! a || ! b ) return false;
	return sameNumbers( a.eye, b.eye ) && sameNumbers( a.target, b.target ) && sameNumbers( a.up, b.up ) &&
		a.fov_y_deg === b.fov_y_deg && a.width === b.width && a.height === b.height && a.near === b.near && a.far === b.far;
}

/** The figures of a verdict worth keeping across a reload (not its point arrays). */
export function verdictSummary( v ) {
	return {
		go: v.go, mode: v.mode, globalRmseMm: v.globalRmseMm ?? null, localRmseMm: v.localRmseMm ?? null,
		overlap: v.overlap ?? null, iterations: v.iterations ?? null, failed: v.failed ?? [],
	};
}

export class Model {
	constructor() {
		this.signals = createSignals( [
			'cadChanged', 'scanChanged', 'clicksChanged', 'taggedChanged', 'selectionChanged', 'poseChanged',
			'viewChanged', 'configChanged', 'visibilityChanged', 'progressChanged', 'verdictChanged',
			'deviationsChanged', 'historyChanged', 'message', 'busyChanged', 'toolChanged', 'compareChanged',
			'storageChanged', 'restoredChanged', 'resultChanged', 'readOnlyChanged', 'layersChanged', 'drawnChanged',
			'stepChanged', 'seamsChanged', 'seamsTaggedChanged', 'robotPoseChanged', 'placementChoiceChanged',
		] );
		this.history = new History( this );
		this.cad = null; // {name, sha256, triangles, vertices, aabbMin, aabbMax, positions, indices, source}
		this.scan = null; // {name, sha256, points, patches, positions, sources: [{blob, name}]}
		this.clicks = [];
		this.tagged = null; // {frame: 'cad' | 'robot', points: [{p1, p2, xAxis, yAxis, zAxis}]}
		// The job's seams in welding order, as the job file has them: [{name, follow: [click,
		// click] | clicks: [click...], torch: {work_angle_deg?, travel_angle_deg, roll_deg}}].
		// The tapped points (clicks) are one more tapped seam, welded last, when there are seams.
		this.seams = [];
		this.seamDefaults = null; // config.seams in full (Session.defaultSeamConfig)
		// The seams as the core tagged them (Session.tagSeams): {seams: [{name, kind, lengthMm,
		// points: [{point, approach, xAxis, yAxis, zAxis, tangent, faces}]}]}, CAD frame.
		this.seamsTagged = null;
		// Follow edge: the start tap while the end is awaited (tool 'follow').
		this.seamStart = null;
		this.selected = - 1;
		this.pose = IDENTITY.slice();
		this.view = null; // a job's view: {eye, target, up, fov_y_deg, width, height, near, far}
		this.jobView = null; // the view the job came with (the scanner's)
		this.config = null;
		this.robotPose = null; // the arm at the Robot panel's target (Session.robotPose)
		this.visibility = null; // {samples, coverage, points, pose, view}
		this.progress = null;
		// Issue 17: the placements to choose from when the scan fits several ({placements:
		// [{robotFromCad, fitness, rmseMm, weldShiftMm}], best first; previewed: the index shown}),
		// and the three-point placement's taps ({cad: [click], scan: [click]}, tool 'three').
		this.placementChoice = null;
		this.threePoints = null;
		this.verdict = null; // as the core gave it; `restored: true` when taken back from the device
		// The verdict's record to keep with the job (the core's Session.result(): its inputs'
		// digests, the verdict, the exported files), while the verdict stands.
		this.result = null;
		// Why the last verdict was cleared: {what: 'points' | 'placement' | 'cad' | 'scan' |
		// 'settings' | 'visibility', by: 'undo' | 'redo' | null}, until the next verdict.
		this.cleared = null;
		this.readOnly = false; // another tab edits the job (tabs.js)
		this.readOnlyReason = null;
		this.deviations = null; // {values: Float32Array, rangeMm}
		this.busy = null;
		this.tool = 'none'; // 'none' | 'add' | 'retap' | 'follow' | 'move' | 'rotate' | 'base-move' | 'base-rotate'
		this.showBefore = false; // after registration: show the part where it was placed before
		this.jobSource = null; // the job file last opened: {blob, name}
		this.restored = null; // a job restored from this device: {verdict: summary | null}
		this.storage = { status: 'off', unsaved: [], persisted: null }; // the autosave's state
		// What the 3D view shows (the user can hide each); the visible samples are hidden once a
		// registration exists (its distance colours are what matters then) and shown again by
		// the next visibility.
		this.layers = { scan: true, cad: true, visible: true, points: true, frames: true, welds: true };
		// The standing error and the step it concerns ('files', 'points', 'visibility',
		// 'register', 'export', or null for one no step clears): cleared when that step succeeds.
		this.error = null;
		// Reopens a file a ReplaceFileCommand undoes or redoes (set by app.js).
		this.reopen = null;
	}

	/** Shows or hides a layer of the 3D view. */
	setLayer( name, shown ) {
		this.layers = { ...this.layers, [ name ]: shown };
		this.signals.layersChanged.dispatch( this.layers );
	}

	/** The job as the autosave keeps it (the files are kept beside it, see storage.js). */
	toJSON() {
		return {
			config: this.config,
			clicks: this.clicks,
			seams: this.seams,
			selected: this.selected,
			pose: this.pose,
			view: this.view,
			jobView: this.jobView,
			history: this.history.toJSON(),
			verdict: this.verdict ? verdictSummary( this.verdict ) : ( this.restored?.verdict ?? null ),
			result: this.verdict ? this.result : null,
		};
	}

	/** A job restored from this device; its verdict (a summary) is shown until the job changes. */
	setRestored( restored ) {
		this.restored = restored;
		this.signals.restoredChanged.dispatch( restored );
	}

	/** The record of the standing verdict to keep with the job (null: none to keep). */
	setResult( result ) {
		this.result = result;
		this.signals.resultChanged.dispatch( result );
	}

	/** Read-only while another tab edits the job: edits are refused (history.js). */
	setReadOnly( readOnly, reason = null ) {
		this.readOnly = readOnly;
		this.readOnlyReason = reason; // 'released' when this tab gave the job to another
		this.signals.readOnlyChanged.dispatch( readOnly );
	}

	/** An edit of `what` makes the verdict stale: it is cleared, and the panel says why. */
	invalidate( what ) {
		if ( this.verdict !== null ) this.cleared = { what, by: this.history.acting };
		this.setVerdict( null );
	}

	/** A new job: no reason for a cleared verdict stands. */
	forgetCleared() {
		this.cleared = null;
		this.signals.verdictChanged.dispatch( this.verdict );
	}

	setStorage( storage ) {
		this.storage = storage;
		this.signals.storageChanged.dispatch( storage );
	}

	/** Offline (a CAD model is loaded) or online (taps on the scan). */
	get mode() {
		return this.cad ? 'offline' : 'online';
	}

	setCad( cad ) {
		this.cad = cad;
		this.invalidate( 'cad' );
		this.resetResults();
		this.signals.cadChanged.dispatch( cad );
	}

	setScan( scan ) {
		this.scan = scan;
		this.invalidate( 'scan' );
		this.resetResults();
		this.signals.scanChanged.dispatch( scan );
	}

	setClicks( clicks, selected = this.selected ) {
		this.clicks = clicks;
		this.forgetRestored();
		this.selected = Math.min( selected, clicks.length - 1 );
		this.invalidate( 'points' );
		this.signals.clicksChanged.dispatch( clicks );
		this.signals.selectionChanged.dispatch( this.selected );
	}

	/** The job's seams (an edit of the path: the verdict is stale). */
	setSeams( seams ) {
		this.seams = seams;
		this.forgetRestored();
		this.invalidate( 'points' );
		this.signals.seamsChanged.dispatch( seams );
	}

	setSeamsTagged( tagged ) {
		this.seamsTagged = tagged;
		this.signals.seamsTaggedChanged.dispatch( tagged );
	}

	/** Follow edge: the start tap (null: none yet); the step line follows it. */
	setSeamStart( click ) {
		this.seamStart = click;
		this.signals.toolChanged.dispatch( this.tool );
	}

	/** The seams the core plans (register, job file): the job's seams, then its tapped points
	 * as one more tapped seam; null for a job of clicks only (one tapped seam, as before). */
	jobSeams() {
		if ( this.seams.length === 0 ) return null;
		if ( this.clicks.length === 0 ) return this.seams;
		const names = new Set( this.seams.map( ( s ) => s.name.trim() ) );
		let name = 'tapped points';
		for ( let k = 2; names.has( name ); k ++ ) name = `tapped points ${k}`;
		return [ ...this.seams, { name, clicks: this.clicks, torch: { travel_angle_deg: 10, roll_deg: 0 } } ];
	}

	/** What register and restoreResult take: `{seams}` or the clicks. */
	get planPoints() {
		const seams = this.jobSeams();
		return seams ? { seams } : this.clicks;
	}

	/** Whether the job has anything to weld. */
	get hasPoints() {
		return this.clicks.length > 0 || this.seams.length > 0;
	}

	setTagged( tagged ) {
		this.tagged = tagged;
		this.signals.taggedChanged.dispatch( tagged );
	}

	select( index ) {
		this.selected = index;
		this.signals.selectionChanged.dispatch( index );
	}

	setPose( pose ) {
		this.pose = pose;
		// A placement set (by any means) settles a choice between placements.
		if ( this.placementChoice ) this.setPlacementChoice( null );
		this.forgetRestored();
		this.invalidate( 'placement' );
		this.setVisibility( null );
		this.signals.poseChanged.dispatch( pose );
	}

	setView( view, { fromCamera = false } = {} ) {
		this.view = view;
		this.signals.viewChanged.dispatch( view, fromCamera );
	}

	setConfig( config ) {
		this.config = config;
		this.signals.configChanged.dispatch( config );
	}

	setThresholds( thresholds ) {
		this.forgetRestored();
		// A restored verdict cannot be evaluated again under other thresholds (app.js pushConfig).
		if ( this.verdict?.restored ) this.invalidate( 'settings' );
		this.config = { ...this.config, thresholds };
		this.signals.configChanged.dispatch( this.config );
	}

	/** `config.seams` set: a verdict made under other seam settings no longer stands (the
	 * step and the fit change the points themselves), and the seams are tagged again. */
	/** `config.seams` in full: a config leaves it out while it is the default. */
	get seamConfig() {
		return this.config?.seams ?? this.seamDefaults ?? null;
	}

	/** `config.robot` set (or none): the verdict is evaluated again under it (app.js
	 * pushConfig); a restored verdict has nothing behind it to solve again. */
	setRobot( robot ) {
		this.forgetRestored();
		if ( this.verdict?.restored ) this.invalidate( 'settings' );
		const config = { ...this.config };
		if ( robot ) config.robot = robot;
		else delete config.robot;
		this.config = config;
		this.signals.configChanged.dispatch( this.config );
	}

	/** The arm posed at a target for drawing (Session.robotPose, with `target`), or null. */
	setRobotPose( posed ) {
		this.robotPose = posed;
		this.signals.robotPoseChanged.dispatch( posed );
	}

	setSeamConfig( seams ) {
		this.forgetRestored();
		this.invalidate( 'settings' );
		this.config = { ...this.config, seams };
		this.signals.configChanged.dispatch( this.config );
	}

	setVisibility( visibility ) {
		this.visibility = visibility;
		if ( visibility !== null && ! this.layers.visible ) this.setLayer( 'visible', true );
		if ( visibility !== null ) this.invalidate( 'visibility' );
		else this.setVerdict( null );
		this.signals.visibilityChanged.dispatch( visibility );
	}

	/** Whether visibility was computed for the current placement and view. */
	visibilityIsCurrent( view ) {
		const v = this.visibility;
		return v !== null && sameNumbers( v.pose, this.pose ) && sameView( v.view, view );
	}

	/** The placements the user must choose between (or null): nothing is registered meanwhile;
	 * the previewed one is drawn (displayPose). */
	setPlacementChoice( choice ) {
		this.placementChoice = choice;
		this.signals.placementChoiceChanged.dispatch( choice );
	}

	setProgress( progress ) {
		this.progress = progress;
		this.signals.progressChanged.dispatch( progress );
	}

	setVerdict( verdict ) {
		if ( verdict !== null ) {
			this.forgetRestored();
			this.cleared = null;
		}
		if ( verdict === null && this.verdict === null ) return;
		// A new registration (not the same one checked again under other thresholds) hides the
		// visible samples; the user may show them again.
		const fresh = this.verdict === null;
		this.verdict = verdict;
		if ( fresh && verdict?.robotFromCad && this.layers.visible ) this.setLayer( 'visible', false );
		if ( this.result !== null ) this.setResult( null );
		if ( this.showBefore ) this.setShowBefore( false );
		if ( verdict === null ) this.setDeviations( null );
		this.signals.verdictChanged.dispatch( verdict );
	}

	setDeviations( deviations ) {
		if ( deviations === null && this.deviations === null ) return;
		this.deviations = deviations;
		this.signals.deviationsChanged.dispatch( deviations );
	}

	setBusy( busy ) {
		this.busy = busy;
		this.signals.busyChanged.dispatch( busy );
	}

	/** Before / after view: the part at its placement before registration, or registered. */
	setShowBefore( before ) {
		this.showBefore = before;
		this.signals.compareChanged.dispatch( before );
	}

	setTool( tool ) {
		this.tool = tool;
		this.seamStart = null;
		this.threePoints = tool === 'three' ? { cad: [], scan: [] } : null;
		this.signals.toolChanged.dispatch( tool );
	}

	/** Says something to the user; an error names the step it concerns (`step`), so that it
	 * is cleared when that step succeeds (stepDone). */
	message( text, kind = 'info', step = null ) {
		this.error = kind === 'error' ? { text, step } : null;
		this.signals.message.dispatch( text, kind );
	}

	/** A step succeeded: its standing error (if any) is taken down. */
	stepDone( step ) {
		if ( this.error && this.error.step === step ) {
			this.error = null;
			this.signals.message.dispatch( '', 'info' );
		}
	}

	/** The restored verdict no longer describes the job (an edit, a new file, a new verdict). */
	forgetRestored() {
		if ( this.restored ) this.setRestored( null );
	}

	resetResults() {
		this.forgetRestored();
		this.setVisibility( null );
		this.setVerdict( null );
		this.setProgress( null );
	}

	/** The registered pose when there is a verdict, else the placement before registration. */
	get displayPose() {
		if ( this.placementChoice ) return this.placementChoice.placements[ this.placementChoice.previewed ].robotFromCad;
		if ( this.showBefore ) return this.pose;
		if ( this.verdict && this.verdict.robotFromCad ) return this.verdict.robotFromCad;
		if ( this.progress && this.progress.robotFromCad ) return this.progress.robotFromCad;
		return this.pose;
	}
}
