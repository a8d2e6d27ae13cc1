// The page's panels: toolbar, files, points, placement, checks, verdict, progress, legend and
// messages. They read the model, listen to its signals and run commands or app actions; they
// never call each other.

import * as THREE from 'three';
import { Strings } from './strings.js';
import { RemovePointCommand, MovePointCommand, SetPointsCommand, SetPoseCommand, SetThresholdsCommand } from './commands.js';
import { IDENTITY } from './model.js';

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
		const s = model.signals;
		for ( const signal of [ 'cadChanged', 'scanChanged', 'clicksChanged', 'verdictChanged', 'historyChanged', 'busyChanged', 'visibilityChanged', 'toolChanged', 'viewChanged', 'selectionChanged' ] ) {
			s[ signal ].add( () => this.updateButtons() );
		}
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
		s.deviationsChanged.add( () => this.showLegend() );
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
	}

	wireToolbar() {
		const a = this.actions;
		const m = this.model;
		$( 'add-points' ).addEventListener( 'click', () => m.setTool( m.tool === 'add' ? 'none' : 'add' ) );
		$( 'move-point' ).addEventListener( 'click', () => {
			if ( m.tool === 'retap' ) return m.setTool( 'none' );
			m.setTool( 'retap' );
			m.message( m.selected >= 0 ? Strings.retapHint : Strings.selectFirst );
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
		$( 'export-xml' ).addEventListener( 'click', () => a.exportXml() );
		$( 'export-rapid' ).addEventListener( 'click', () => a.exportRapid() );
		$( 'save-job' ).addEventListener( 'click', () => a.saveJob() );
		m.signals.toolChanged.add( ( tool ) => {
			$( 'add-points' ).setAttribute( 'aria-pressed', String( tool === 'add' ) );
			$( 'move-point' ).setAttribute( 'aria-pressed', String( tool === 'retap' ) );
			$( 'move-part' ).setAttribute( 'aria-pressed', String( tool === 'move' ) );
			$( 'rotate-part' ).setAttribute( 'aria-pressed', String( tool === 'rotate' ) );
		} );
	}

	updateButtons() {
		const m = this.model;
		const busy = m.busy !== null;
		const loaded = Boolean( m.cad || m.scan );
		const set = ( id, enabled ) => {
			$( id ).disabled = ! enabled;
		};
		set( 'add-points', loaded );
		set( 'move-point', m.clicks.length > 0 && ! busy );
		set( 'show-before', Boolean( m.verdict && m.verdict.robotFromCad ) && ! busy );
		set( 'undo', m.history.canUndo() && ! busy );
		set( 'redo', m.history.canRedo() && ! busy );
		set( 'fit-view', loaded );
		set( 'scanner-view', Boolean( m.jobView ) );
		set( 'move-part', Boolean( m.cad ) && ! busy );
		set( 'rotate-part', Boolean( m.cad ) && ! busy );
		set( 'compute-visibility', Boolean( m.cad ) && ! busy );
		set( 'register', Boolean( m.scan ) && m.clicks.length > 0 && ! busy );
		const go = Boolean( m.verdict && m.verdict.go );
		set( 'export-xml', go && ! busy );
		set( 'export-rapid', go && ! busy );
		set( 'save-job', loaded && ! busy );
		set( 'open-sample', ! busy );
		set( 'open-sample-stripes', ! busy );
		set( 'new-job', ! busy );
		set( 'delete-point', m.selected >= 0 && ! busy );
		set( 'point-up', m.selected > 0 && ! busy );
		set( 'point-down', m.selected >= 0 && m.selected < m.clicks.length - 1 && ! busy );
		set( 'clear-points', m.clicks.length > 0 && ! busy );
		set( 'apply-pose', Boolean( m.cad ) && ! busy );
		set( 'reset-pose', Boolean( m.cad ) && ! busy );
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

	showVerdict() {
		const box = $( 'verdict' );
		const v = this.model.verdict;
		box.className = 'verdict';
		box.replaceChildren();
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
			const t = v.thresholds;
			const table = document.createElement( 'table' );
			const row = ( name, value, limit, ok ) => {
				const tr = document.createElement( 'tr' );
				const cells = [ name, value, limit, ok ? Strings.passed : Strings.failedMark ];
				cells.forEach( ( text, i ) => {
					const td = document.createElement( 'td' );
					td.textContent = text;
					if ( i === 3 ) td.className = ok ? 'pass' : 'fail';
					tr.append( td );
				} );
				table.append( tr );
			};
			row( Strings.globalRmse, `${fmt( v.globalRmseMm )} mm`, `${Strings.limit} ${fmt( t.global_mm )}`, v.globalRmseMm <= t.global_mm );
			if ( v.localRmseMm !== null && v.localRmseMm !== undefined ) row( Strings.localRmse, `${fmt( v.localRmseMm )} mm`, `${Strings.limit} ${fmt( t.local_mm )}`, v.localRmseMm <= t.local_mm );
			row( Strings.overlap, `${fmt( v.overlap * 100, 1 )} %`, `${Strings.minimum} ${fmt( t.min_overlap * 100, 1 )}`, v.overlap >= t.min_overlap );
			const tr = document.createElement( 'tr' );
			tr.innerHTML = '<td></td><td></td><td></td><td></td>';
			tr.children[ 0 ].textContent = Strings.iterations;
			tr.children[ 1 ].textContent = String( v.iterations );
			tr.children[ 2 ].textContent = v.converged ? Strings.converged : Strings.notConverged;
			table.append( tr );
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
		const reading = m.busy === 'load' && m.progress?.kind === 'read';
		panel.hidden = ! registering && ! reading;
		$( 'cancel' ).hidden = ! registering;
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

	showLegend() {
		const d = this.model.deviations;
		$( 'legend' ).hidden = ! d;
		if ( ! d ) return;
		$( 'legend-min' ).textContent = `−${d.rangeMm.toFixed( 2 )}`;
		$( 'legend-max' ).textContent = `+${d.rangeMm.toFixed( 2 )}`;
	}

	wireMessages() {
		this.model.signals.message.add( ( text, kind ) => {
			const el = $( 'message' );
			el.textContent = text;
			el.className = `overlay ${kind === 'error' ? 'error' : ''}`;
			clearTimeout( this.messageTimer );
			if ( kind !== 'error' ) this.messageTimer = setTimeout( () => {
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

	wireKeys() {
		document.addEventListener( 'keydown', ( e ) => {
			if ( e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement ) return;
			const mod = e.ctrlKey || e.metaKey;
			if ( mod && e.key.toLowerCase() === 'z' ) {
				e.preventDefault();
				if ( e.shiftKey ) this.model.history.redo();
				else this.model.history.undo();
			} else if ( mod && e.key.toLowerCase() === 'y' ) {
				e.preventDefault();
				this.model.history.redo();
			} else if ( ( e.key === 'Delete' || e.key === 'Backspace' ) && this.model.selected >= 0 ) {
				this.model.history.execute( new RemovePointCommand( this.model, this.model.selected ) );
			}
		} );
	}
}
