// The page's panels: toolbar, files, points, placement, checks, verdict, progress, legend and
// messages. They read the model, listen to its signals and run commands or app actions; they
// never call each other.

import * as THREE from 'three';
import { Strings } from './strings.js';
import { RemovePointCommand, MovePointCommand, SetPointsCommand, SetPoseCommand, SetThresholdsCommand } from './commands.js';
import { IDENTITY } from './model.js';
import { COLORS } from './viewer.js';

const $ = ( id ) => document.getElementById( id );

function fmt( v, digits = 3 ) {
	return Number.isFinite( v ) ? v.toFixed( digits ) : '–';
}

export class Panels {
	/**
	 * @param {import('./model.js').Model} model
	 * @param {object} actions the app's actions (files, steps, exports)
	 */
	constructor( model, actions ) {
		this.model = model;
		this.actions = actions;
		this.wireToolbar();
		this.wireFiles();
		this.wirePoints();
		this.wirePose();
		this.wireChecks();
		this.wireMessages();
		this.wireDrop();
		this.wireKeys();
		this.wireLayers();
		const s = model.signals;
		for ( const signal of [ 'cadChanged', 'scanChanged', 'clicksChanged', 'seamsChanged', 'verdictChanged', 'historyChanged', 'busyChanged', 'visibilityChanged', 'toolChanged', 'viewChanged', 'selectionChanged', 'placementChoiceChanged' ] ) {
			s[ signal ].add( () => this.updateButtons() );
		}
		for ( const signal of [ 'cadChanged', 'scanChanged', 'clicksChanged', 'seamsChanged', 'verdictChanged', 'busyChanged', 'visibilityChanged', 'toolChanged', 'selectionChanged', 'readOnlyChanged', 'restoredChanged', 'placementChoiceChanged' ] ) {
			s[ signal ].add( () => this.showStep() );
		}
		s.busyChanged.add( () => this.showFiles() );
		s.drawnChanged.add( ( drawn ) => this.showLegend( drawn ) );
		s.layersChanged.add( () => this.showLayers() );
		s.cadChanged.add( () => this.showFiles() );
		s.scanChanged.add( () => this.showFiles() );
		s.taggedChanged.add( () => this.showPoints() );
		s.clicksChanged.add( () => this.showPoints() );
		s.selectionChanged.add( () => this.showPoints() );
		s.poseChanged.add( () => this.showPose() );
		s.configChanged.add( () => this.showConfig() );
		s.verdictChanged.add( () => this.showVerdict() );
		s.progressChanged.add( () => this.showProgress() );
		s.visibilityChanged.add( () => this.showVisibility() );
		s.busyChanged.add( () => this.showProgress() );
		s.restoredChanged.add( () => this.showVerdict() );
		s.storageChanged.add( () => this.showStorage() );
		s.readOnlyChanged.add( () => this.showReadOnly() );
		$( 'take-over' ).addEventListener( 'click', () => this.actions.takeOver() );
		this.showFiles();
		this.showPoints();
		this.showPose();
		this.showVerdict();
		this.updateButtons();
		this.showStep();
		this.showLayers();
	}

	wireToolbar() {
		const a = this.actions;
		const m = this.model;
		$( 'add-points' ).addEventListener( 'click', () => m.setTool( m.tool === 'add' ? 'none' : 'add' ) );
		$( 'move-point' ).addEventListener( 'click', () => {
			if ( m.tool === 'retap' ) return m.setTool( 'none' );
			m.setTool( 'retap' );
			m.message( m.selected >= 0 ? Strings.retapHint( m.selected ) : Strings.selectFirst );
		} );
		$( 'show-before' ).addEventListener( 'click', () => m.setShowBefore( ! m.showBefore ) );
		m.signals.compareChanged.add( ( before ) => $( 'show-before' ).setAttribute( 'aria-pressed', String( before ) ) );
		$( 'move-part' ).addEventListener( 'click', () => m.setTool( m.tool === 'move' ? 'none' : 'move' ) );
		$( 'rotate-part' ).addEventListener( 'click', () => m.setTool( m.tool === 'rotate' ? 'none' : 'rotate' ) );
		$( 'undo' ).addEventListener( 'click', () => m.history.undo() );
		$( 'redo' ).addEventListener( 'click', () => m.history.redo() );
		$( 'fit-view' ).addEventListener( 'click', () => a.fitView() );
		$( 'scanner-view' ).addEventListener( 'click', () => a.scannerView() );
		$( 'compute-visibility' ).addEventListener( 'click', () => a.computeVisibility() );
		$( 'register' ).addEventListener( 'click', () => a.register() );
		$( 'cancel' ).addEventListener( 'click', () => a.cancelRegistration() );
		$( 'place-auto' ).addEventListener( 'click', () => a.placeAutomatically() );
		$( 'place-three' ).addEventListener( 'click', () => a.placeByThreePoints( m.tool !== 'three' ) );
		$( 'placement-three' ).addEventListener( 'click', () => a.placeByThreePoints( true ) );
		$( 'placement-close' ).addEventListener( 'click', () => a.dismissPlacementChoice() );
		// Esc on the dialog: as the close button (the part stays where it was).
		$( 'placement-dialog' ).addEventListener( 'cancel', ( e ) => {
			e.preventDefault();
			a.dismissPlacementChoice();
		} );
		m.signals.placementChoiceChanged.add( () => this.showPlacementChoice() );
		$( 'export-xml' ).addEventListener( 'click', () => a.exportXml() );
		$( 'export-rapid' ).addEventListener( 'click', () => a.exportRapid() );
		$( 'save-job' ).addEventListener( 'click', () => a.saveJob() );
		m.signals.toolChanged.add( ( tool ) => {
			$( 'add-points' ).setAttribute( 'aria-pressed', String( tool === 'add' ) );
			$( 'move-point' ).setAttribute( 'aria-pressed', String( tool === 'retap' ) );
			$( 'move-part' ).setAttribute( 'aria-pressed', String( tool === 'move' ) );
			$( 'rotate-part' ).setAttribute( 'aria-pressed', String( tool === 'rotate' ) );
			$( 'place-three' ).setAttribute( 'aria-pressed', String( tool === 'three' ) );
		} );
	}

	/** The choice between placements the scan fits about as well (issue 17): a dialog listing
	 * them best first, each with its fitness and how far it puts the weld points from the best,
	 * each previewable (the part drawn there) and usable; closed when there is no choice. */
	showPlacementChoice() {
		const m = this.model;
		const dialog = $( 'placement-dialog' );
		const choice = m.placementChoice;
		if ( ! choice ) {
			if ( dialog.open ) dialog.close();
			return;
		}
		const list = $( 'placement-options' );
		list.replaceChildren();
		choice.placements.forEach( ( p, i ) => {
			const li = document.createElement( 'li' );
			li.classList.toggle( 'previewed', i === choice.previewed );
			const text = document.createElement( 'p' );
			text.id = `placement-option-${i}`;
			text.textContent = Strings.chooseOption( i, p );
			const row = document.createElement( 'div' );
			row.className = 'row';
			const preview = document.createElement( 'button' );
			preview.type = 'button';
			preview.textContent = Strings.choosePreview;
			preview.setAttribute( 'aria-label', Strings.choosePreviewName( i ) );
			preview.setAttribute( 'aria-pressed', String( i === choice.previewed ) );
			preview.addEventListener( 'click', () => m.setPlacementChoice( { ...choice, previewed: i } ) );
			const use = document.createElement( 'button' );
			use.type = 'button';
			use.textContent = Strings.chooseUse;
			use.setAttribute( 'aria-describedby', text.id );
			use.addEventListener( 'click', () => this.actions.usePlacement( i ) );
			row.append( preview, use );
			li.append( text, row );
			list.append( li );
		} );
		if ( ! dialog.open ) dialog.showModal();
	}

	updateButtons() {
		const m = this.model;
		const busy = m.busy !== null;
		const loaded = Boolean( m.cad || m.scan );
		// A disabled button says why in its tooltip (the first reason that holds).
		const set = ( id, ...reasons ) => {
			const why = reasons.find( ( r ) => r );
			$( id ).disabled = Boolean( why );
			if ( why ) $( id ).title = why;
			else $( id ).removeAttribute( 'title' );
		};
		const wait = busy && Strings.whyBusy;
		const files = ! loaded && Strings.whyNeedFiles;
		const cad = ! m.cad && Strings.whyNeedCad;
		const points = m.clicks.length === 0 && Strings.whyNeedPoints;
		const selection = m.selected < 0 && Strings.whyNeedSelection;
		const go = Boolean( m.verdict && m.verdict.go );
		const exportWhy = ! go && ( m.verdict ? Strings.whyNoGo : Strings.whyNeedGo );
		set( 'add-points', files );
		set( 'move-point', points, wait );
		set( 'show-before', ! ( m.verdict && m.verdict.robotFromCad ) && Strings.whyNeedRegistration, wait );
		set( 'undo', ! m.history.canUndo() && Strings.whyNothingToUndo, wait );
		set( 'redo', ! m.history.canRedo() && Strings.whyNothingToRedo, wait );
		set( 'fit-view', files );
		set( 'scanner-view', ! m.jobView && Strings.whyNoScannerView );
		set( 'move-part', cad, wait );
		set( 'rotate-part', cad, wait );
		set( 'compute-visibility', cad, wait );
		set( 'register', ( ! m.scan || ! m.hasPoints ) && Strings.whyNeedScanAndPoints, m.placementChoice && Strings.whyChoosePlacement, wait );
		const cadAndScan = ( ! m.cad || ! m.scan ) && Strings.whyNeedCadAndScan;
		set( 'place-auto', cadAndScan, wait );
		set( 'place-three', cadAndScan, wait );
		set( 'export-xml', exportWhy, wait );
		set( 'export-rapid', exportWhy, wait );
		set( 'save-job', files, wait );
		set( 'open-sample', wait );
		set( 'open-sample-stripes', wait );
		set( 'new-job', wait );
		set( 'delete-point', selection, wait );
		set( 'point-up', selection || ( m.selected === 0 && Strings.whyFirstPoint ), wait );
		set( 'point-down', selection || ( m.selected >= m.clicks.length - 1 && Strings.whyLastPoint ), wait );
		set( 'clear-points', points, wait );
		set( 'apply-pose', cad, wait );
		set( 'reset-pose', cad, wait );
	}

	/** What to do next, always in one place (over the 3D view): the mode's instructions while
	 * one is on, else the step of the journey the job is at ("2 of 5: ..."). */
	showStep() {
		const m = this.model;
		const el = $( 'step' );
		const online = ! m.cad && Boolean( m.scan );
		const n = online ? 4 : 5;
		let text;
		if ( m.readOnly ) text = Strings.stepReadOnly;
		else if ( m.busy === 'load' ) text = Strings.stepBusyLoad;
		else if ( m.busy === 'visibility' ) text = Strings.stepBusyVisibility;
		else if ( m.busy === 'register' ) text = Strings.stepBusyRegister;
		else if ( m.busy === 'place' ) text = Strings.stepBusyPlace;
		else if ( m.placementChoice ) text = Strings.stepChoose;
		else if ( m.tool === 'three' ) {
			const t = m.threePoints;
			text = t.cad.length < 3 ? Strings.stepThreeCad( t.cad.length ) : Strings.stepThreeScan( t.scan.length );
		}
		else if ( m.tool === 'add' ) text = Strings.stepAdd;
		else if ( m.tool === 'retap' ) text = Strings.stepRetap( m.selected );
		else if ( m.tool === 'follow' ) text = m.seamStart ? Strings.stepFollowEnd : Strings.stepFollowStart;
		else if ( m.tool === 'move' || m.tool === 'rotate' ) text = Strings.stepGizmo;
		else if ( ! m.cad || ! m.scan ) {
			text = online && m.clicks.length === 0 ? Strings.step( 2, n, Strings.stepPointsOnline )
				: online ? Strings.step( 3, n, Strings.stepRegister ) : Strings.step( 1, n, Strings.stepOpen );
			if ( online && m.verdict ) text = Strings.step( 4, n, Strings.stepExport );
		} else if ( ! m.hasPoints ) text = Strings.step( 2, n, Strings.stepPoints );
		else if ( m.verdict ) text = m.verdict.go ? Strings.step( 5, n, Strings.stepExport ) : Strings.step( 4, n, Strings.stepNoGo( this.failedNames().join( ', ' ) ) );
		else if ( ! m.visibility ) text = Strings.step( 3, n, Strings.stepVisibility );
		else text = Strings.step( 4, n, Strings.stepRegister );
		el.textContent = text;
	}

	wireFiles() {
		$( 'cad-file' ).addEventListener( 'change', ( e ) => {
			const files = [ ...e.target.files ];
			// A .gltf picked with its .bin (and textures): they go with it.
			if ( files.length > 1 ) this.actions.openCadFiles( files );
			else if ( files.length ) this.actions.openCad( files[ 0 ], files[ 0 ].name );
			e.target.value = '';
		} );
		$( 'scan-file' ).addEventListener( 'change', ( e ) => {
			const files = [ ...e.target.files ];
			if ( files.length ) this.actions.openScans( files );
			e.target.value = '';
		} );
		$( 'job-file' ).addEventListener( 'change', ( e ) => {
			const file = e.target.files[ 0 ];
			if ( file ) this.actions.openJob( file, file.name );
			e.target.value = '';
		} );
		$( 'open-sample' ).addEventListener( 'click', () => this.actions.openSampleAction() );
		$( 'open-sample-stripes' ).addEventListener( 'click', () => this.actions.openSampleAction( { stripes: true } ) );
		$( 'new-job' ).addEventListener( 'click', () => this.actions.newJob() );
		$( 'cad-units' ).addEventListener( 'change', ( e ) => this.actions.setUnits( 'cad', e.target.value ) );
		$( 'scan-units' ).addEventListener( 'change', ( e ) => this.actions.setUnits( 'scan', e.target.value ) );
	}

	showStorage() {
		$( 'storage-info' ).textContent = Strings.storageInfo( this.model.storage );
		$( 'storage-info' ).classList.toggle( 'warn', this.model.storage.status !== 'saved' );
	}

	showFiles() {
		const m = this.model;
		$( 'cad-info' ).textContent = m.cad ? Strings.cadInfo( m.cad ) : Strings.noCad;
		$( 'scan-info' ).textContent = m.scan ? Strings.scanInfo( m.scan ) : Strings.noScan;
		// The file inputs show what is loaded (not "No file chosen"), also after a file that
		// failed to open or one the user chose not to open.
		if ( m.busy !== null ) return;
		const sources = [
			[ 'cad-file', m.cad ? [ m.cad.source, ...( m.cad.source?.beside ?? [] ) ] : [] ],
			[ 'scan-file', m.scan ? m.scan.sources.flatMap( ( s ) => [ s, ...( s.calibration ? [ s.calibration, s.pose ] : [] ), ...( s.beside ?? [] ) ] ) : [] ],
			[ 'job-file', m.jobSource ? [ m.jobSource ] : [] ],
		];
		for ( const [ id, list ] of sources ) {
			try {
				const transfer = new DataTransfer();
				for ( const s of list ) if ( s?.blob && s.name ) transfer.items.add( s.blob instanceof File && s.blob.name === s.name ? s.blob : new File( [ s.blob ], s.name ) );
				$( id ).files = transfer.files;
			} catch {
				// A browser without a settable FileList: the info lines say what is loaded.
			}
		}
	}

	wirePoints() {
		const m = this.model;
		$( 'delete-point' ).addEventListener( 'click', () => {
			if ( m.selected >= 0 ) m.history.execute( new RemovePointCommand( m, m.selected ) );
		} );
		$( 'point-up' ).addEventListener( 'click', () => {
			if ( m.selected > 0 ) m.history.execute( new MovePointCommand( m, m.selected, m.selected - 1 ) );
		} );
		$( 'point-down' ).addEventListener( 'click', () => {
			if ( m.selected >= 0 && m.selected < m.clicks.length - 1 ) m.history.execute( new MovePointCommand( m, m.selected, m.selected + 1 ) );
		} );
		$( 'clear-points' ).addEventListener( 'click', () => m.history.execute( new SetPointsCommand( m, [] ) ) );
	}

	showPoints() {
		const m = this.model;
		const list = $( 'points' );
		list.replaceChildren();
		const tagged = m.tagged && m.tagged.points.length === m.clicks.length ? m.tagged.points : null;
		m.clicks.forEach( ( click, i ) => {
			const li = document.createElement( 'li' );
			const button = document.createElement( 'button' );
			button.type = 'button';
			button.textContent = Strings.point( i, tagged ? tagged[ i ].p2 : click.origin );
			button.setAttribute( 'aria-pressed', String( i === m.selected ) );
			button.addEventListener( 'click', () => m.select( i ) );
			li.append( button );
			list.append( li );
		} );
		$( 'no-points' ).textContent = m.clicks.length ? '' : Strings.noPoints;
		this.updateButtons();
	}

	wirePose() {
		const box = $( 'pose-fields' );
		this.poseInputs = Strings.poseFields.map( ( field, i ) => {
			const label = document.createElement( 'label' );
			const input = document.createElement( 'input' );
			input.type = 'number';
			input.step = i < 3 ? '1' : '0.5';
			input.inputMode = 'decimal';
			input.setAttribute( 'aria-label', Strings.poseField( field ) );
			label.append( field, input );
			box.append( label );
			input.addEventListener( 'keydown', ( e ) => {
				if ( e.key === 'Enter' ) this.applyPose();
			} );
			return input;
		} );
		$( 'apply-pose' ).addEventListener( 'click', () => this.applyPose() );
		$( 'reset-pose' ).addEventListener( 'click', () => this.model.history.execute( new SetPoseCommand( this.model, IDENTITY.slice() ) ) );
	}

	/** The numeric placement (mm, degrees XYZ) as robot_from_cad. */
	applyPose() {
		const v = this.poseInputs.map( ( input ) => Number( input.value ) || 0 );
		const euler = new THREE.Euler( ...v.slice( 3 ).map( THREE.MathUtils.degToRad ), 'XYZ' );
		const m = new THREE.Matrix4().makeRotationFromEuler( euler );
		m.setPosition( v[ 0 ], v[ 1 ], v[ 2 ] );
		this.model.history.execute( new SetPoseCommand( this.model, m.toArray() ) );
	}

	showPose() {
		const m = new THREE.Matrix4().fromArray( this.model.pose );
		const position = new THREE.Vector3();
		const quaternion = new THREE.Quaternion();
		m.decompose( position, quaternion, new THREE.Vector3() );
		const euler = new THREE.Euler().setFromQuaternion( quaternion, 'XYZ' );
		const values = [ position.x, position.y, position.z, ...[ euler.x, euler.y, euler.z ].map( THREE.MathUtils.radToDeg ) ];
		this.poseInputs.forEach( ( input, i ) => {
			const v = Math.abs( values[ i ] ) < 1e-9 ? 0 : values[ i ];
			input.value = String( Number( v.toFixed( i < 3 ? 3 : 4 ) ) );
		} );
	}

	wireChecks() {
		const change = () => {
			const c = this.model.config;
			if ( ! c ) return;
			const read = ( id, scale, fallback ) => {
				const v = Number( $( id ).value );
				return Number.isFinite( v ) && $( id ).value !== '' ? v / scale : fallback;
			};
			const thresholds = {
				global_mm: read( 'global-limit', 1, c.thresholds.global_mm ),
				local_mm: read( 'local-limit', 1, c.thresholds.local_mm ),
				min_overlap: Math.min( 1, Math.max( 0, read( 'overlap-limit', 100, c.thresholds.min_overlap ) ) ),
			};
			this.model.history.execute( new SetThresholdsCommand( this.model, thresholds ) );
		};
		for ( const id of [ 'global-limit', 'local-limit', 'overlap-limit' ] ) $( id ).addEventListener( 'change', change );
	}

	showConfig() {
		const c = this.model.config;
		if ( ! c ) return;
		$( 'global-limit' ).value = String( c.thresholds.global_mm );
		$( 'local-limit' ).value = String( c.thresholds.local_mm );
		$( 'overlap-limit' ).value = String( Number( ( c.thresholds.min_overlap * 100 ).toFixed( 4 ) ) );
		$( 'cad-units' ).value = c.units.cad;
		$( 'scan-units' ).value = c.units.scan;
	}

	showVisibility() {
		const v = this.model.visibility;
		$( 'visibility-info' ).textContent = v ? Strings.visibilityText( v ) : '';
	}

	/** Read-only while another tab edits the job: the page is inert but for the banner. */
	showReadOnly() {
		const m = this.model;
		const banner = $( 'tab-banner' );
		banner.hidden = ! m.readOnly;
		$( 'tab-text' ).textContent = m.readOnly ? ( m.readOnlyReason === 'released' ? Strings.tabReleased : Strings.tabReadOnly ) : '';
		$( 'take-over' ).disabled = false;
		for ( const el of document.querySelectorAll( 'body > header, body > main' ) ) el.inert = m.readOnly;
	}

	/** The checks of an offline verdict, every one with pass or fail, the failed ones first:
	 * [{name, value, limit, ok, words}] (words: the value is words that may wrap, not a figure). */
	checkRows( v ) {
		const t = v.thresholds;
		const failed = new Set( v.checks.map( ( c ) => c.check ) );
		const rows = [];
		if ( failed.has( 'registration' ) ) {
			rows.push( { name: Strings.checkRegistration, value: Strings.failedMark, limit: '', ok: false } );
			return rows;
		}
		const hasLocal = v.localRmseMm !== null && v.localRmseMm !== undefined;
		rows.push(
			{ name: Strings.globalRmse, value: `${fmt( v.globalRmseMm )} mm`, limit: `${Strings.limit} ${fmt( t.global_mm )} mm`, ok: ! failed.has( 'global_rmse' ) },
			{ name: Strings.localRmse, value: hasLocal ? `${fmt( v.localRmseMm )} mm` : Strings.notMeasured, limit: `${Strings.limit} ${fmt( t.local_mm )} mm`, ok: hasLocal && ! failed.has( 'local_rmse' ) },
			{ name: Strings.overlap, value: `${fmt( v.overlap * 100, 1 )} %`, limit: `${Strings.minimum} ${fmt( t.min_overlap * 100, 1 )} %`, ok: ! failed.has( 'overlap' ) },
			{ name: Strings.checkPinned, value: failed.has( 'free_motion' ) ? Strings.notPinned : Strings.pinned, limit: '', ok: ! failed.has( 'free_motion' ) },
		);
		const spread = v.spreadMm;
		rows.push( {
			name: Strings.checkRepeatable,
			value: Number.isFinite( spread ) ? `${fmt( spread )} mm` : ( spread === null || spread === undefined ? Strings.notRun : '∞' ),
			limit: `${Strings.limit} ${fmt( t.local_mm )} mm`,
			// Not run because the part is not pinned down: it cannot pass.
			ok: ! failed.has( 'not_repeatable' ) && ! failed.has( 'free_motion' ),
		} );
		const notMoved = v.checks.filter( ( c ) => c.check === 'point_not_moved' ).map( ( c ) => c.index );
		const n = v.points?.length ?? 0;
		rows.push( { name: Strings.checkMoved, value: notMoved.length ? Strings.failedPoints( notMoved ) : Strings.movedCount( n - notMoved.length, n ), limit: Strings.limitAll, ok: notMoved.length === 0, words: true } );
		// Failed first, each group in the core's order.
		return [ ...rows.filter( ( r ) => ! r.ok ), ...rows.filter( ( r ) => r.ok ) ];
	}

	/** The names of the failed checks of the standing verdict (for the banner and the step). */
	failedNames() {
		const v = this.model.verdict;
		if ( ! v || v.go ) return [];
		if ( v.mode !== 'offline' ) return v.failed;
		return this.checkRows( v ).filter( ( r ) => ! r.ok ).map( ( r ) => r.name );
	}

	/** After Register: the side panel shows the verdict, which comes first in it while it
	 * stands (the banner is in the view). */
	showVerdictSection() {
		$( 'side' ).scrollTop = 0;
	}

	/** The verdict in the 3D view and the toolbar: the word, its colour, the failed checks. */
	showBanner() {
		const v = this.model.verdict;
		const banner = $( 'verdict-banner' );
		const badge = $( 'toolbar-verdict' );
		for ( const el of [ banner, badge ] ) {
			el.hidden = ! v;
			el.classList.toggle( 'go', Boolean( v?.go ) );
			el.classList.toggle( 'nogo', Boolean( v && ! v.go ) );
		}
		if ( ! v ) return;
		const text = v.go ? ( v.mode === 'online' ? Strings.bannerOnline : Strings.go ) : Strings.bannerNoGo( this.failedNames().join( ', ' ) );
		banner.textContent = text;
		badge.textContent = v.go ? Strings.go : Strings.noGo;
		badge.title = text;
	}

	showVerdict() {
		const box = $( 'verdict' );
		const v = this.model.verdict;
		box.className = 'verdict';
		box.replaceChildren();
		this.showBanner();
		$( 'side' ).classList.toggle( 'has-verdict', Boolean( v ) );
		if ( ! v ) {
			const { restored, cleared } = this.model;
			if ( cleared ) box.textContent = Strings.resultCleared( cleared );
			else box.textContent = restored ? Strings.restoredVerdict( restored.verdict ) : Strings.noVerdict;
			return;
		}
		box.classList.add( v.go ? 'go' : 'nogo' );
		const big = document.createElement( 'div' );
		big.className = 'big';
		big.textContent = v.go ? Strings.go : Strings.noGo;
		const sentence = document.createElement( 'div' );
		sentence.textContent = v.mode === 'online' ? Strings.onlineSentence : ( v.go ? Strings.goSentence : Strings.noGoSentence );
		// Spaces between the blocks keep the words apart in textContent ("GO the path...").
		box.append( big, ' ', sentence, ' ' );
		if ( v.mode === 'offline' ) {
			// Every check with pass or fail, the failed ones first, with their values and limits.
			const table = document.createElement( 'table' );
			const head = document.createElement( 'tr' );
			for ( const text of [ Strings.checkCheck, Strings.checkValue, Strings.checkLimit, Strings.checkResult ] ) {
				const th = document.createElement( 'th' );
				th.scope = 'col';
				th.textContent = text;
				head.append( th );
			}
			const thead = document.createElement( 'thead' );
			thead.append( head );
			const tbody = document.createElement( 'tbody' );
			// Figures do not wrap (a number stays with its unit); words may.
			const row = ( name, value, limit, result, className, { words = false, limitWords = false } = {} ) => {
				const tr = document.createElement( 'tr' );
				const th = document.createElement( 'th' );
				th.scope = 'row';
				th.textContent = name;
				tr.append( th );
				[ value, limit, result ].forEach( ( text, i ) => {
					const td = document.createElement( 'td' );
					td.textContent = text;
					if ( i === 2 && className ) td.className = className;
					if ( ( i === 0 && ! words ) || ( i === 1 && ! limitWords ) ) td.classList.add( 'figure' );
					tr.append( td );
				} );
				if ( className === 'fail' ) tr.className = 'failed-row';
				tbody.append( tr );
			};
			for ( const r of this.checkRows( v ) ) row( r.name, r.value, r.limit, r.ok ? Strings.passed : Strings.failedMark, r.ok ? 'pass' : 'fail', { words: r.words } );
			if ( Number.isFinite( v.iterations ) ) row( Strings.iterations, String( v.iterations ), v.converged ? Strings.converged : Strings.notConverged, '', null, { limitWords: true } );
			table.append( thead, tbody );
			box.append( table, ' ' );
		}
		if ( v.failed.length ) {
			const ul = document.createElement( 'ul' );
			for ( const f of v.failed ) {
				const li = document.createElement( 'li' );
				li.textContent = f;
				ul.append( li );
			}
			box.append( ul );
		}
		if ( v.restored ) {
			const note = document.createElement( 'p' );
			note.className = 'restored-note';
			note.textContent = Strings.verdictRestored;
			box.append( ' ', note );
		}
	}

	showProgress() {
		const m = this.model;
		const panel = $( 'progress-panel' );
		const registering = m.busy === 'register';
		const placing = m.busy === 'place';
		const reading = m.busy === 'load' && m.progress?.kind === 'read';
		panel.hidden = ! registering && ! reading && ! placing;
		$( 'cancel' ).hidden = ! registering && ! placing;
		$( 'progress' ).removeAttribute( 'aria-valuenow' );
		if ( placing ) {
			const p = m.progress?.kind === 'place' ? m.progress : null;
			const fraction = p && p.total > 0 ? ( p.stage === 'leaders' ? 1 : p.done / p.total ) : 0;
			$( 'progress' ).setAttribute( 'aria-label', Strings.placeProgressLabel );
			$( 'progress' ).value = fraction;
			$( 'progress' ).setAttribute( 'aria-valuenow', String( fraction ) );
			$( 'progress-text' ).textContent = p ? Strings.placeProgressText( p ) : Strings.placing;
			return;
		}
		if ( reading ) {
			$( 'progress' ).setAttribute( 'aria-label', Strings.readProgressLabel );
			$( 'progress' ).value = m.progress.fraction;
			$( 'progress-text' ).textContent = m.progress.text;
			return;
		}
		if ( ! registering ) return;
		$( 'progress' ).setAttribute( 'aria-label', Strings.progressLabel );
		const p = m.progress;
		$( 'progress' ).value = p ? p.iteration / p.maxIterations : 0;
		$( 'progress-text' ).textContent = p ? Strings.progressText( p ) : Strings.registering;
	}

	/** The legend of what the 3D view draws now (`drawn`: the viewer's keys): the distance
	 * scale while the scan is coloured by it, and a swatch for everything else on screen. */
	showLegend( drawn ) {
		const d = this.model.deviations;
		const scale = drawn.has( 'deviations' ) && d;
		$( 'legend-scale' ).hidden = ! scale;
		if ( scale ) {
			$( 'legend-min' ).textContent = `−${d.rangeMm.toFixed( 2 )}`;
			$( 'legend-max' ).textContent = `+${d.rangeMm.toFixed( 2 )}`;
		}
		const hex = ( c ) => `#${c.toString( 16 ).padStart( 6, '0' )}`;
		const entries = [
			[ 'scan', COLORS.scan, Strings.legendScan, 'dot' ],
			[ 'far', COLORS.unknown, Strings.legendScanFar( this.actions.deviationCutoffMm ), 'dot' ],
			[ 'cad', COLORS.cad, Strings.legendCad, 'box' ],
			[ 'cadDimmed', COLORS.cad, Strings.legendCadDimmed, 'box dim' ],
			[ 'visible', COLORS.visible, Strings.legendVisible, 'dot' ],
			[ 'p1', COLORS.p1, Strings.legendP1, 'ball' ],
			[ 'p2', COLORS.p2, Strings.legendP2, 'ball' ],
			[ 'selected', COLORS.selected, Strings.legendSelected, 'ball' ],
			[ 'path', COLORS.path, Strings.legendPath, 'line' ],
			[ 'approach', COLORS.approach, Strings.legendApproach, 'line' ],
			[ 'frames', null, Strings.legendFrames, 'frame' ],
			[ 'seam', COLORS.seam, Strings.legendSeam, 'line' ],
			[ 'torch', COLORS.torch, Strings.legendTorch, 'ball' ],
			[ 'correction', null, Strings.legendCorrection( this.actions.viewer?.correctionRangeMm() ?? 0.5 ), 'gradient' ],
			[ 'weld', COLORS.weld, Strings.legendWeld, 'ball' ],
			[ 'failed', COLORS.failed, Strings.legendFailed, 'ball' ],
		];
		const list = $( 'legend-items' );
		list.replaceChildren();
		for ( const [ key, color, text, shape ] of entries ) {
			if ( ! drawn.has( key ) ) continue;
			const li = document.createElement( 'li' );
			li.dataset.key = key;
			const swatch = document.createElement( 'span' );
			swatch.className = `swatch ${shape}`;
			swatch.setAttribute( 'aria-hidden', 'true' );
			if ( color !== null ) swatch.style.setProperty( '--swatch', hex( color ) );
			li.append( swatch, text );
			list.append( li );
		}
		$( 'legend' ).hidden = ! scale && list.children.length === 0;
	}

	/** The layers of the 3D view as toggle buttons (pressed: shown). */
	wireLayers() {
		const m = this.model;
		const box = $( 'layers' );
		this.layerButtons = {};
		for ( const [ key, label ] of [
			[ 'scan', Strings.layerScan ], [ 'cad', Strings.layerCad ], [ 'visible', Strings.layerVisible ],
			[ 'points', Strings.layerPoints ], [ 'frames', Strings.layerFrames ], [ 'welds', Strings.layerWelds ],
		] ) {
			const button = document.createElement( 'button' );
			button.type = 'button';
			button.textContent = label;
			button.addEventListener( 'click', () => m.setLayer( key, ! m.layers[ key ] ) );
			box.append( button );
			this.layerButtons[ key ] = button;
		}
	}

	showLayers() {
		for ( const [ key, button ] of Object.entries( this.layerButtons ) ) button.setAttribute( 'aria-pressed', String( this.model.layers[ key ] ) );
	}

	wireMessages() {
		this.model.signals.message.add( ( text, kind ) => {
			const el = $( 'message' );
			el.textContent = text;
			el.className = `overlay ${kind === 'error' ? 'error' : ''}`;
			clearTimeout( this.messageTimer );
			if ( kind !== 'error' && text ) this.messageTimer = setTimeout( () => {
				el.textContent = '';
			}, 6000 );
		} );
	}

	wireDrop() {
		const zone = $( 'drop-zone' );
		let depth = 0;
		document.addEventListener( 'dragenter', ( e ) => {
			e.preventDefault();
			depth ++;
			zone.hidden = false;
		} );
		document.addEventListener( 'dragleave', () => {
			depth = Math.max( 0, depth - 1 );
			if ( depth === 0 ) zone.hidden = true;
		} );
		document.addEventListener( 'dragover', ( e ) => e.preventDefault() );
		document.addEventListener( 'drop', ( e ) => {
			e.preventDefault();
			depth = 0;
			zone.hidden = true;
			const files = [ ...( e.dataTransfer?.files ?? [] ) ];
			if ( files.length ) this.actions.openDropped( files );
		} );
	}

	/** Keyboard: undo / redo, delete the selected point, Escape leaves any mode, and a letter
	 * for each main step (the toolbar's aria-keyshortcuts), as its button does when enabled. */
	wireKeys() {
		const press = ( id ) => {
			if ( ! $( id ).disabled ) $( id ).click();
		};
		const letters = { a: 'add-points', m: 'move-point', v: 'compute-visibility', r: 'register', f: 'fit-view' };
		document.addEventListener( 'keydown', ( e ) => {
			if ( e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement ) return;
			const m = this.model;
			const mod = e.ctrlKey || e.metaKey;
			const busy = m.busy !== null;
			if ( e.key === 'Escape' ) {
				if ( m.tool !== 'none' ) {
					e.preventDefault();
					m.setTool( 'none' );
				}
			} else if ( mod && e.key.toLowerCase() === 'z' ) {
				e.preventDefault();
				if ( busy ) return;
				if ( e.shiftKey ) m.history.redo();
				else m.history.undo();
			} else if ( mod && e.key.toLowerCase() === 'y' ) {
				e.preventDefault();
				if ( ! busy ) m.history.redo();
			} else if ( ( e.key === 'Delete' || e.key === 'Backspace' ) && m.selected >= 0 && ! busy ) {
				m.history.execute( new RemovePointCommand( m, m.selected ) );
			} else if ( ! mod && ! e.altKey && ! e.repeat && letters[ e.key.toLowerCase() ] ) {
				e.preventDefault();
				press( letters[ e.key.toLowerCase() ] );
			}
		} );
	}
}
