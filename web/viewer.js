// The 3D view (the page's one <canvas>): three.js renders what the core computed, turns taps
// into camera rays and renders the depth pass. The scene's world is the robot frame; the CAD
// sits in a group placed by robot_from_cad, its markers and visible samples inside it (CAD
// frame). No geometry is computed here: positions come from the core.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { TransformControls } from 'three/addons/controls/TransformControls.js';
import { renderDepth } from './depth.js';

// The paper's Fig. 2: p1 blue, p2 green, tool axes x yellow, y red, z green. The legend
// (panels.js) shows these colours for what is drawn (`drawn()`).
export const COLORS = {
	background: 0x1b1f24,
	cad: 0xb8c4d0,
	scan: 0x7fa7c9,
	visible: 0xff8a1f,
	p1: 0x2f6bff,
	p2: 0x19c35a,
	xAxis: 0xffd000,
	yAxis: 0xff2d2d,
	zAxis: 0x19c35a,
	path: 0xffffff,
	approach: 0x8899aa,
	selected: 0xff3df5,
	weld: 0x00e5ff,
	failed: 0xff2d2d,
	unknown: 0x555b63,
	torch: 0xffc400,
	seam: 0xff3df5,
	// the robot (issue 15): a target's reach, and the arm drawn as its chain
	reached: 0x19c35a,
	outOfReach: 0xff2d2d,
	limit: 0xff8a1f,
	arm: 0xf2f2f2,
	joint: 0xffc400,
};

/** The colour of a robot target's reach (Session's verdict.robot.reach). */
export function reachColor( reach ) {
	if ( reach === 'reached' ) return COLORS.reached;
	if ( reach === 'out_of_reach' ) return COLORS.outOfReach;
	return COLORS.limit;
}

/** The colour of a seam point's correction onto the real seam: green at 0 mm, yellow halfway,
 * red at `maxMm` and beyond (the legend's gradient). */
export function correctionColor( mm, maxMm, out ) {
	const t = Math.max( 0, Math.min( 1, mm / maxMm ) );
	if ( t < 0.5 ) return out.setRGB( 0.1 + 1.8 * t * 0.9, 0.76 + t * 0.1, 0.35 * ( 1 - 2 * t ) );
	return out.setRGB( 1, 0.82 * ( 1 - ( t - 0.5 ) * 1.65 ), 0 );
}

/** The diverging colour of a signed distance: blue (behind) - white (on) - red (in front). */
export function deviationColor( d, rangeMm, out ) {
	if ( ! Number.isFinite( d ) ) return out.setHex( COLORS.unknown );
	const t = Math.max( - 1, Math.min( 1, d / rangeMm ) );
	if ( t < 0 ) return out.setRGB( 1 + t * 0.85, 1 + t * 0.6, 1 );
	return out.setRGB( 1, 1 - t * 0.7, 1 - t * 0.85 );
}

export class Viewer {
	/**
	 * @param {HTMLCanvasElement} canvas
	 * @param {import('./model.js').Model} model
	 * @param {{onTap: (ray) => void, onPick: (index) => void, onPoseEdited: (pose) => void}} handlers
	 *   rays in the robot frame; the index of a point whose marker was tapped; poses column-major
	 */
	constructor( canvas, model, handlers ) {
		this.canvas = canvas;
		this.model = model;
		this.handlers = handlers;
		this.dirty = true;
		this.frames = 0;

		this.renderer = new THREE.WebGLRenderer( { canvas, antialias: true } );
		this.renderer.setPixelRatio( Math.min( window.devicePixelRatio || 1, 2 ) );
		this.scene = new THREE.Scene();
		this.scene.background = new THREE.Color( COLORS.background );
		this.camera = new THREE.PerspectiveCamera( 45, 1, 1, 5000 );
		this.camera.up.set( 0, 0, 1 );
		this.camera.position.set( 400, - 400, 400 );
		this.scene.add( this.camera );
		this.scene.add( new THREE.HemisphereLight( 0xffffff, 0x303844, 1.6 ) );
		const headlight = new THREE.DirectionalLight( 0xffffff, 1.4 );
		headlight.position.set( 0.3, 0.6, 1 );
		this.camera.add( headlight );

		this.cadGroup = new THREE.Group();
		this.cadGroup.matrixAutoUpdate = false;
		this.scene.add( this.cadGroup );
		this.cadMaterial = new THREE.MeshStandardMaterial( {
			color: COLORS.cad, flatShading: true, side: THREE.DoubleSide, metalness: 0.1, roughness: 0.7,
			polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1,
		} );
		this.cadMesh = null;
		this.visiblePoints = null;
		this.scanPoints = null;
		this.cadMarkers = new THREE.Group();
		this.cadGroup.add( this.cadMarkers );
		// Issue 14: each seam's line and a torch (a cone along the tool's z) at each of its points.
		this.seamMarkers = new THREE.Group();
		this.cadGroup.add( this.seamMarkers );
		// After Register: the torch glyphs on the real seam points (robot frame).
		this.realTorchMarkers = new THREE.Group();
		this.scene.add( this.realTorchMarkers );
		this.robotMarkers = new THREE.Group();
		this.scene.add( this.robotMarkers );
		// The paper's Fig. 5: each weld point moved onto the scan, with its approach line.
		this.weldMarkers = new THREE.Group();
		this.scene.add( this.weldMarkers );
		// The robot at the Robot panel's target: lines between the core's link origins, a
		// sphere at each joint (robot frame).
		this.robotArm = new THREE.Group();
		this.scene.add( this.robotArm );
		this.pickables = [];

		this.raycaster = new THREE.Raycaster();
		this.pointers = new Map();
		this.multiTouch = false;
		this.makeOrbit();

		// The gizmo for pre-orienting the CAD moves a handle; the CAD follows it.
		this.handle = new THREE.Object3D();
		this.scene.add( this.handle );
		this.transform = new TransformControls( this.camera, canvas );
		this.transform.setSpace( 'world' );
		this.transform.addEventListener( 'dragging-changed', ( e ) => {
			this.orbit.enabled = ! e.value;
		} );
		this.transform.addEventListener( 'objectChange', () => {
			this.handle.updateMatrix();
			this.cadGroup.matrix.copy( this.handle.matrix );
			this.cadGroup.matrixWorldNeedsUpdate = true;
			this.requestRender();
		} );
		this.transform.addEventListener( 'mouseUp', () => {
			this.handle.updateMatrix();
			this.handlers.onPoseEdited( this.handle.matrix.toArray() );
		} );
		this.transform.addEventListener( 'change', () => this.requestRender() );
		this.gizmo = this.transform.getHelper();
		this.gizmo.visible = false;
		this.transform.enabled = false;
		this.scene.add( this.gizmo );

		// Issue 15: the robot's base (config.robot.robot_from_base) as a small marker with its
		// axes, moved by a gizmo of its own (tools 'base-move' and 'base-rotate'). The marker
		// follows the drag; the pose is handed on once, when the drag ends (onBaseEdited, one
		// undo step, the robot solved again then, not per frame).
		this.baseMarker = new THREE.Group();
		this.baseMarker.name = 'robot-base';
		this.baseMarker.visible = false;
		const baseBox = new THREE.Mesh( new THREE.BoxGeometry( 1, 1, 0.4 ), new THREE.MeshBasicMaterial( { color: COLORS.joint, depthTest: false, transparent: true, opacity: 0.8 } ) );
		baseBox.position.z = - 0.2;
		baseBox.renderOrder = 15;
		this.baseMarker.add( baseBox, new THREE.AxesHelper( 1.5 ) );
		this.scene.add( this.baseMarker );
		this.baseTransform = new TransformControls( this.camera, canvas );
		this.baseTransform.setSpace( 'local' );
		this.baseTransform.addEventListener( 'dragging-changed', ( e ) => {
			this.orbit.enabled = ! e.value;
			if ( ! e.value ) this.baseEdited();
		} );
		this.baseTransform.addEventListener( 'change', () => this.requestRender() );
		this.baseGizmo = this.baseTransform.getHelper();
		this.baseGizmo.visible = false;
		this.baseTransform.enabled = false;
		this.scene.add( this.baseGizmo );

		canvas.addEventListener( 'pointerdown', ( e ) => this.pointerDown( e ) );
		canvas.addEventListener( 'pointerup', ( e ) => this.pointerUp( e ) );
		canvas.addEventListener( 'pointercancel', ( e ) => this.pointers.delete( e.pointerId ) );

		const resize = () => this.resize();
		new ResizeObserver( resize ).observe( canvas.parentElement );
		resize();

		const s = model.signals;
		s.cadChanged.add( ( cad ) => this.setCad( cad ) );
		s.scanChanged.add( ( scan ) => this.setScan( scan ) );
		s.taggedChanged.add( () => this.updateMarkers() );
		s.seamsTaggedChanged.add( () => this.updateSeamMarkers() );
		s.selectionChanged.add( () => this.updateMarkers() );
		s.poseChanged.add( () => this.updatePlacement() );
		s.progressChanged.add( () => this.updatePlacement() );
		s.placementChoiceChanged.add( () => this.updatePlacement() );
		s.verdictChanged.add( () => {
			this.updatePlacement();
			this.updateWeldMarkers();
			this.updateSeamMarkers();
		} );
		s.compareChanged.add( () => {
			this.updatePlacement();
			this.updateWeldMarkers();
			this.updateSeamMarkers();
		} );
		s.visibilityChanged.add( ( v ) => this.setVisibility( v ) );
		s.robotPoseChanged.add( () => this.updateRobotArm() );
		s.configChanged.add( () => this.updateBaseMarker() );
		s.deviationsChanged.add( ( d ) => this.colorScan( d ) );
		s.viewChanged.add( ( view, fromCamera ) => {
			if ( ! fromCamera ) this.applyView( view );
		} );
		s.toolChanged.add( ( tool ) => this.setTool( tool ) );
		s.layersChanged.add( () => this.applyLayers() );

		const loop = () => {
			this.frames ++;
			if ( this.dirty ) {
				this.dirty = false;
				const t0 = performance.now();
				this.renderer.render( this.scene, this.camera );
				this.renderMs = performance.now() - t0;
			}
			requestAnimationFrame( loop );
		};
		requestAnimationFrame( loop );
	}

	requestRender() {
		this.dirty = true;
	}

	/** OrbitControls orbit about camera.up, which they read once: remake them when up changes. */
	makeOrbit() {
		const target = this.orbit ? this.orbit.target.clone() : new THREE.Vector3();
		const enabled = this.orbit ? this.orbit.enabled : true;
		if ( this.orbit ) this.orbit.dispose();
		const position = this.camera.position.clone();
		this.orbit = new OrbitControls( this.camera, this.canvas );
		this.orbit.target.copy( target );
		this.orbit.enabled = enabled;
		this.orbit.screenSpacePanning = true;
		// With the view focused, the arrow keys pan (OrbitControls' keys).
		this.orbit.listenToKeyEvents( this.canvas );
		// The constructor's update() re-derives the position; keep it exact.
		this.camera.position.copy( position );
		this.camera.lookAt( target );
		this.orbit.addEventListener( 'change', () => {
			this.requestRender();
			this.model.setView( this.viewFromCamera(), { fromCamera: true } );
		} );
	}

	/** The model's view with eye, target, up and fov from the on-screen camera. */
	viewFromCamera() {
		const base = this.model.view ?? this.defaultViewSize();
		return {
			...base,
			eye: this.camera.position.toArray(),
			target: this.orbit.target.toArray(),
			up: this.camera.up.toArray(),
			fov_y_deg: this.camera.fov,
		};
	}

	defaultViewSize() {
		const w = Math.max( 64, Math.min( 2048, Math.round( this.canvas.clientWidth ) ) );
		const h = Math.max( 64, Math.min( 2048, Math.round( this.canvas.clientHeight ) ) );
		return { width: w, height: h, near: this.camera.near, far: this.camera.far };
	}

	/** Puts the on-screen camera exactly at a job view (eye, target, up, fov, near, far). */
	applyView( view ) {
		if ( ! view ) return;
		const up = new THREE.Vector3().fromArray( view.up );
		const upChanged = ! up.equals( this.camera.up );
		this.camera.up.copy( up );
		this.camera.position.fromArray( view.eye );
		this.camera.fov = view.fov_y_deg;
		this.camera.near = view.near;
		this.camera.far = view.far;
		this.camera.updateProjectionMatrix();
		this.orbit.target.fromArray( view.target );
		if ( upChanged ) this.makeOrbit();
		this.camera.lookAt( this.orbit.target );
		this.camera.updateMatrixWorld( true );
		this.requestRender();
	}

	resize() {
		const parent = this.canvas.parentElement;
		const w = Math.max( 1, parent.clientWidth );
		const h = Math.max( 1, parent.clientHeight );
		this.renderer.setSize( w, h, false );
		this.canvas.style.width = `${w}px`;
		this.canvas.style.height = `${h}px`;
		this.camera.aspect = w / h;
		this.camera.updateProjectionMatrix();
		this.requestRender();
	}

	/** A size for markers: a fraction of the part's (or scan's) diagonal. */
	scale() {
		const src = this.model.cad ?? this.model.scan;
		if ( ! src || ! src.aabbMin ) return 1;
		const d = new THREE.Vector3().fromArray( src.aabbMax ).sub( new THREE.Vector3().fromArray( src.aabbMin ) ).length();
		return Math.max( d, 1 );
	}

	setCad( cad ) {
		if ( this.cadMesh ) {
			this.cadGroup.remove( this.cadMesh );
			this.cadMesh.geometry.dispose();
			this.cadMesh = null;
		}
		this.setVisibility( null );
		if ( cad ) {
			const geometry = new THREE.BufferGeometry();
			geometry.setAttribute( 'position', new THREE.BufferAttribute( cad.positions, 3 ) );
			geometry.setIndex( new THREE.BufferAttribute( cad.indices, 1 ) );
			this.cadMesh = new THREE.Mesh( geometry, this.cadMaterial );
			this.cadGroup.add( this.cadMesh );
		}
		this.updatePlacement();
		this.updateMarkers();
		this.applyLayers();
	}

	setScan( scan ) {
		if ( this.scanPoints ) {
			this.scene.remove( this.scanPoints );
			this.scanPoints.geometry.dispose();
			this.scanPoints = null;
		}
		if ( scan ) {
			const geometry = new THREE.BufferGeometry();
			geometry.setAttribute( 'position', new THREE.BufferAttribute( scan.positions, 3 ) );
			geometry.setAttribute( 'color', new THREE.BufferAttribute( new Float32Array( scan.positions.length ), 3 ) );
			const material = new THREE.PointsMaterial( { size: 2, sizeAttenuation: false, vertexColors: true } );
			this.scanPoints = new THREE.Points( geometry, material );
			this.scene.add( this.scanPoints );
			this.colorScan( null );
		}
		this.applyLayers();
	}

	colorScan( deviations ) {
		if ( ! this.scanPoints ) return;
		const colors = this.scanPoints.geometry.getAttribute( 'color' );
		const c = new THREE.Color();
		const n = colors.count;
		if ( deviations && deviations.values.length === n ) {
			for ( let i = 0; i < n; i ++ ) {
				deviationColor( deviations.values[ i ], deviations.rangeMm, c );
				colors.setXYZ( i, c.r, c.g, c.b );
			}
		} else {
			c.setHex( COLORS.scan );
			for ( let i = 0; i < n; i ++ ) colors.setXYZ( i, c.r, c.g, c.b );
		}
		colors.needsUpdate = true;
		this.applyLayers();
	}

	setCadDimmed( dimmed ) {
		this.cadMaterial.transparent = dimmed;
		this.cadMaterial.opacity = dimmed ? 0.35 : 1;
		this.cadMaterial.depthWrite = ! dimmed;
		this.cadMaterial.needsUpdate = true;
	}

	/** The paper's Fig. 4: the visible samples as points, the CAD dimmed. */
	setVisibility( visibility ) {
		if ( this.visiblePoints ) {
			this.cadGroup.remove( this.visiblePoints );
			this.visiblePoints.geometry.dispose();
			this.visiblePoints = null;
		}
		if ( visibility && visibility.points ) {
			const geometry = new THREE.BufferGeometry();
			geometry.setAttribute( 'position', new THREE.BufferAttribute( visibility.points, 3 ) );
			const material = new THREE.PointsMaterial( { size: 2, sizeAttenuation: false, color: COLORS.visible } );
			this.visiblePoints = new THREE.Points( geometry, material );
			this.cadGroup.add( this.visiblePoints );
		}
		this.applyLayers();
	}

	/** Shows the layers the user left on (model.layers); the CAD is see-through while the
	 * visible samples or the scan's distance colours are shown. Tells the legend. */
	applyLayers() {
		const layers = this.model.layers;
		if ( this.scanPoints ) this.scanPoints.visible = layers.scan;
		if ( this.cadMesh ) this.cadMesh.visible = layers.cad;
		if ( this.visiblePoints ) this.visiblePoints.visible = layers.visible;
		for ( const child of [ ...this.seamMarkers.children, ...this.realTorchMarkers.children ] ) child.visible = child.userData.layer === 'frames' ? layers.frames : layers.points;
		for ( const group of [ this.cadMarkers, this.robotMarkers ] ) {
			for ( const child of group.children ) child.visible = child.userData.layer === 'frames' ? layers.frames : layers.points;
		}
		this.weldMarkers.visible = layers.welds;
		const seeThrough = ( Boolean( this.visiblePoints ) && layers.visible ) || ( Boolean( this.model.deviations ) && layers.scan );
		this.setCadDimmed( seeThrough );
		this.requestRender();
		this.model.signals.drawnChanged.dispatch( this.drawn() );
	}

	/** What is on screen, for the legend: the keys of the things drawn and shown. */
	drawn() {
		const layers = this.model.layers;
		const out = new Set();
		const d = this.model.deviations;
		if ( this.scanPoints && layers.scan ) {
			if ( d && d.values.length === this.scanPoints.geometry.getAttribute( 'position' ).count ) {
				out.add( 'deviations' );
				if ( d.values.some( ( v ) => ! Number.isFinite( v ) ) ) out.add( 'far' );
			} else {
				out.add( 'scan' );
			}
		}
		if ( this.cadMesh && layers.cad ) out.add( this.cadMaterial.transparent ? 'cadDimmed' : 'cad' );
		if ( this.visiblePoints && layers.visible ) out.add( 'visible' );
		const tagged = this.model.tagged;
		if ( tagged && tagged.points.length ) {
			if ( layers.points ) {
				out.add( 'p1' ).add( 'p2' ).add( 'approach' );
				if ( tagged.points.length > 1 ) out.add( 'path' );
				if ( this.model.selected >= 0 && this.model.selected < tagged.points.length ) out.add( 'selected' );
			}
			if ( layers.frames ) out.add( 'frames' );
		}
		const seams = this.model.seamsTagged?.seams ?? [];
		if ( seams.some( ( t ) => t.points.length ) ) {
			if ( layers.points ) out.add( 'seam' );
			if ( layers.frames ) out.add( 'torch' );
		}
		const verdict = this.model.verdict;
		if ( layers.welds && verdict && ! this.model.showBefore && verdict.points?.length ) {
			if ( verdict.points.some( ( p ) => p.correctionMm !== null && p.correctionMm !== undefined ) ) out.add( 'correction' );
			if ( verdict.points.some( ( p ) => ! p.failure && ( p.correctionMm === null || p.correctionMm === undefined ) ) ) out.add( 'weld' );
			if ( verdict.points.some( ( p ) => p.failure ) ) out.add( 'failed' );
		}
		return out;
	}

	updatePlacement() {
		this.cadGroup.matrix.fromArray( this.model.displayPose );
		this.cadGroup.matrixWorldNeedsUpdate = true;
		this.placeHandle();
		this.requestRender();
	}

	placeHandle() {
		const m = new THREE.Matrix4().fromArray( this.model.pose );
		m.decompose( this.handle.position, this.handle.quaternion, this.handle.scale );
		this.handle.updateMatrix();
	}

	updateMarkers() {
		for ( const group of [ this.cadMarkers, this.robotMarkers ] ) {
			for ( const child of [ ...group.children ] ) {
				group.remove( child );
				child.geometry?.dispose();
			}
		}
		this.pickables = [];
		const tagged = this.model.tagged;
		if ( tagged && tagged.points.length ) {
			const group = tagged.frame === 'cad' ? this.cadMarkers : this.robotMarkers;
			const size = this.scale();
			const radius = size * 0.008;
			const axis = size * 0.05;
			const sphere = new THREE.SphereGeometry( 1, 16, 12 );
			const material = ( color ) => new THREE.MeshBasicMaterial( { color, depthTest: false, transparent: true } );
			const m1 = material( COLORS.p1 );
			const m2 = material( COLORS.p2 );
			const ms = material( COLORS.selected );
			const axes = [];
			const axisColors = [];
			const approach = [];
			const path = [];
			const v = ( a ) => new THREE.Vector3().fromArray( a );
			tagged.points.forEach( ( p, i ) => {
				const selected = i === this.model.selected;
				const s1 = new THREE.Mesh( sphere, m1 );
				s1.position.fromArray( p.p1 );
				s1.scale.setScalar( radius * 0.8 );
				s1.renderOrder = 10;
				const s2 = new THREE.Mesh( sphere, selected ? ms : m2 );
				s2.position.fromArray( p.p2 );
				s2.scale.setScalar( radius * ( selected ? 1.6 : 1 ) );
				s2.renderOrder = 11;
				s2.userData.index = i;
				s1.userData.index = i;
				group.add( s1, s2 );
				this.pickables.push( s1, s2 );
				const p2 = v( p.p2 );
				for ( const [ key, color ] of [ [ 'xAxis', COLORS.xAxis ], [ 'yAxis', COLORS.yAxis ], [ 'zAxis', COLORS.zAxis ] ] ) {
					const end = p2.clone().addScaledVector( v( p[ key ] ), axis );
					axes.push( p2.x, p2.y, p2.z, end.x, end.y, end.z );
					const c = new THREE.Color( color );
					axisColors.push( c.r, c.g, c.b, c.r, c.g, c.b );
				}
				approach.push( ...p.p1, ...p.p2 );
				path.push( ...p.p2 );
			} );
			const lines = ( positions, material, Type = THREE.LineSegments ) => {
				const g = new THREE.BufferGeometry();
				g.setAttribute( 'position', new THREE.Float32BufferAttribute( positions, 3 ) );
				const line = new Type( g, material );
				line.renderOrder = 9;
				return line;
			};
			const axisGeometry = lines( axes, new THREE.LineBasicMaterial( { vertexColors: true, depthTest: false, transparent: true } ) );
			axisGeometry.geometry.setAttribute( 'color', new THREE.Float32BufferAttribute( axisColors, 3 ) );
			axisGeometry.renderOrder = 12;
			axisGeometry.userData.layer = 'frames';
			group.add( axisGeometry );
			group.add( lines( approach, new THREE.LineBasicMaterial( { color: COLORS.approach, depthTest: false, transparent: true } ) ) );
			if ( path.length > 3 ) group.add( lines( path, new THREE.LineBasicMaterial( { color: COLORS.path, depthTest: false, transparent: true } ), THREE.Line ) );
		}
		this.applyLayers();
	}

	/** The seams the core tagged (CAD frame; robot frame online): a line through each seam's points and a torch
	 * glyph at each point, a cone whose tip is on the point and whose axis is the tool's z
	 * (from the torch into the seam): redrawn whenever the seams or their angles change. */
	updateSeamMarkers() {
		for ( const group of [ this.seamMarkers, this.realTorchMarkers ] ) {
			for ( const child of [ ...group.children ] ) {
				group.remove( child );
				child.geometry?.dispose();
			}
		}
		const seams = this.model.seamsTagged?.seams ?? [];
		// After Register (not in the before view) the followed seams' torches stand on the real
		// seam points the verdict gives, along their real torch axes; the CAD's stay for the rest.
		const verdict = this.model.verdict;
		const real = verdict && ! this.model.showBefore ? ( verdict.points ?? [] ).filter( ( p ) => p.correction !== null && p.correction !== undefined && p.torchAxis ) : [];
		const onReal = new Set( real.map( ( p ) => p.seam ) );
		// On the CAD (moved with its placement), or online on the scan (robot frame).
		const parent = this.model.seamsTagged?.frame === 'robot' ? this.scene : this.cadGroup;
		if ( this.seamMarkers.parent !== parent ) parent.add( this.seamMarkers );
		if ( seams.length ) {
			const size = this.scale();
			const length = size * 0.035;
			const cone = new THREE.ConeGeometry( length * 0.18, length, 14 );
			const torch = new THREE.MeshBasicMaterial( { color: COLORS.torch, depthTest: false, transparent: true, opacity: 0.85 } );
			const lineMaterial = new THREE.LineBasicMaterial( { color: COLORS.seam, depthTest: false, transparent: true } );
			const up = new THREE.Vector3( 0, 1, 0 );
			// ConeGeometry's tip is at +y * length / 2: turned onto z, moved back along it.
			const glyph = ( point, zAxis, group ) => {
				const z = new THREE.Vector3().fromArray( zAxis );
				const mesh = new THREE.Mesh( cone, torch );
				mesh.quaternion.setFromUnitVectors( up, z );
				mesh.position.fromArray( point ).addScaledVector( z, - length / 2 );
				mesh.renderOrder = 14;
				mesh.userData.layer = 'frames';
				mesh.userData.point = point.slice();
				group.add( mesh );
			};
			seams.forEach( ( seam, k ) => {
				const path = [];
				for ( const p of seam.points ) {
					if ( ! onReal.has( k ) ) glyph( p.point, p.zAxis, this.seamMarkers );
					path.push( ...p.point );
				}
				if ( path.length >= 6 ) {
					const g = new THREE.BufferGeometry();
					g.setAttribute( 'position', new THREE.Float32BufferAttribute( path, 3 ) );
					const line = new THREE.Line( g, lineMaterial );
					line.renderOrder = 13;
					line.userData.layer = 'points';
					this.seamMarkers.add( line );
				}
			} );
			for ( const p of real ) glyph( p.weld, p.torchAxis, this.realTorchMarkers );
		}
		this.applyLayers();
	}

	/** The largest correction the legend's colour scale spans, mm: the settings' limit in
	 * adapt mode, else twice the local threshold (and at least what the verdict shows). */
	correctionRangeMm() {
		const c = this.model.config;
		const limit = c?.seams?.mode === 'adapt' ? c.seams.max_correction_mm : 2 * ( c?.thresholds?.local_mm ?? 0.25 );
		return Math.max( 0.05, limit ?? 0.5 );
	}

	/** The translated weld points of the verdict (robot frame), hidden in the before view. */
	updateWeldMarkers() {
		for ( const child of [ ...this.weldMarkers.children ] ) {
			this.weldMarkers.remove( child );
			child.geometry?.dispose();
		}
		const verdict = this.model.verdict;
		if ( verdict && ! this.model.showBefore && verdict.points.length ) {
			const radius = this.scale() * 0.006;
			const sphere = new THREE.SphereGeometry( 1, 16, 12 );
			const material = new THREE.MeshBasicMaterial( { color: COLORS.weld, depthTest: false, transparent: true } );
			const failed = new THREE.MeshBasicMaterial( { color: COLORS.failed, depthTest: false, transparent: true } );
			const lines = [];
			const range = this.correctionRangeMm();
			const reach = verdict.robot?.reach;
			const reachMaterials = new Map();
			const reachMaterial = ( r ) => {
				if ( ! reachMaterials.has( r ) ) reachMaterials.set( r, new THREE.MeshBasicMaterial( { color: reachColor( r ), depthTest: false, transparent: true } ) );
				return reachMaterials.get( r );
			};
			for ( const [ i, p ] of verdict.points.entries() ) {
				let pointMaterial = p.failure ? failed : material;
				// With a robot: the weld point's reach (the worst of its three targets).
				if ( ! p.failure && reach?.[ i ] ) {
					const worst = reach[ i ].find( ( r ) => r === 'out_of_reach' ) ?? reach[ i ].find( ( r ) => r !== 'reached' ) ?? 'reached';
					pointMaterial = reachMaterial( worst );
				}
				// A followed seam's point found on the real seam: coloured by its correction.
				if ( ! p.failure && p.correctionMm !== null && p.correctionMm !== undefined ) {
					pointMaterial = new THREE.MeshBasicMaterial( { color: correctionColor( p.correctionMm, range, new THREE.Color() ), depthTest: false, transparent: true } );
				}
				const s = new THREE.Mesh( sphere, pointMaterial );
				s.position.fromArray( p.weld );
				s.scale.setScalar( radius );
				s.renderOrder = 13;
				this.weldMarkers.add( s );
				lines.push( ...p.approach, ...p.weld );
			}
			const g = new THREE.BufferGeometry();
			g.setAttribute( 'position', new THREE.Float32BufferAttribute( lines, 3 ) );
			const segments = new THREE.LineSegments( g, new THREE.LineBasicMaterial( { color: COLORS.weld, depthTest: false, transparent: true } ) );
			segments.renderOrder = 12;
			this.weldMarkers.add( segments );
			// The real seam found on the scan: a line through each followed seam's points.
			const real = new Map();
			for ( const p of verdict.points ) {
				if ( p.failure || p.correctionMm === null || p.correctionMm === undefined ) continue;
				if ( ! real.has( p.seam ) ) real.set( p.seam, [] );
				real.get( p.seam ).push( ...p.weld );
			}
			const seamMaterial = new THREE.LineBasicMaterial( { color: COLORS.seam, depthTest: false, transparent: true } );
			for ( const path of real.values() ) {
				if ( path.length < 6 ) continue;
				const rg = new THREE.BufferGeometry();
				rg.setAttribute( 'position', new THREE.Float32BufferAttribute( path, 3 ) );
				const line = new THREE.Line( rg, seamMaterial );
				line.renderOrder = 12;
				this.weldMarkers.add( line );
			}
		}
		this.applyLayers();
	}

	/** The arm at the Robot panel's target (model.robotPose), or nothing. */
	updateRobotArm() {
		for ( const child of [ ...this.robotArm.children ] ) {
			this.robotArm.remove( child );
			child.geometry?.dispose();
		}
		const posed = this.model.robotPose;
		if ( posed ) {
			const points = posed.linkOrigins.flat();
			const g = new THREE.BufferGeometry();
			g.setAttribute( 'position', new THREE.Float32BufferAttribute( points, 3 ) );
			const line = new THREE.Line( g, new THREE.LineBasicMaterial( { color: COLORS.arm, depthTest: false, transparent: true } ) );
			line.renderOrder = 14;
			this.robotArm.add( line );
			const sphere = new THREE.SphereGeometry( 1, 16, 12 );
			const material = new THREE.MeshBasicMaterial( { color: COLORS.joint, depthTest: false, transparent: true } );
			// Joints sized to the arm (1.2 % of the chain's length), at least the markers' size.
			let chain = 0;
			for ( let k = 1; k < posed.linkOrigins.length; k ++ ) chain += Math.hypot( ...posed.linkOrigins[ k ].map( ( v, j ) => v - posed.linkOrigins[ k - 1 ][ j ] ) );
			const radius = Math.max( this.scale() * 0.008, chain * 0.012 );
			for ( const o of posed.linkOrigins ) {
				const s = new THREE.Mesh( sphere, material );
				s.position.fromArray( o );
				s.scale.setScalar( radius );
				s.renderOrder = 15;
				this.robotArm.add( s );
			}
			// The torch: flange to TCP.
			const flange = new THREE.Vector3().fromArray( posed.robotFromFlange, 12 );
			const tcp = new THREE.Vector3().fromArray( posed.robotFromTcp, 12 );
			const tg = new THREE.BufferGeometry().setFromPoints( [ flange, tcp ] );
			const torch = new THREE.Line( tg, new THREE.LineBasicMaterial( { color: COLORS.torch, depthTest: false, transparent: true } ) );
			torch.renderOrder = 14;
			this.robotArm.add( torch );
		}
		this.dirty = true;
	}

	/** The base marker at config.robot.robot_from_base (row-major; identity when absent),
	 * shown while the job has a robot; not moved under a drag in progress. */
	updateBaseMarker() {
		const robot = this.model.config?.robot ?? null;
		this.baseMarker.visible = robot !== null;
		if ( robot && ! this.baseTransform.dragging ) {
			const m = new THREE.Matrix4();
			if ( robot.robot_from_base ) m.fromArray( robot.robot_from_base ).transpose();
			m.decompose( this.baseMarker.position, this.baseMarker.quaternion, new THREE.Vector3() );
			this.baseMarker.scale.setScalar( Math.max( 1, this.scale() * 0.06 ) );
			this.baseMarker.updateMatrixWorld( true );
		}
		if ( ! robot && this.baseTransform.object ) this.model.setTool( 'none' );
		this.requestRender();
	}

	/** A base drag ended: the marker's pose, row-major, to the Robot panel. */
	baseEdited() {
		this.baseMarker.updateMatrix();
		const m = new THREE.Matrix4().compose( this.baseMarker.position, this.baseMarker.quaternion, new THREE.Vector3( 1, 1, 1 ) );
		this.handlers.onBaseEdited?.( m.transpose().toArray() );
	}

	setTool( tool ) {
		const base = ( tool === 'base-move' || tool === 'base-rotate' ) && this.model.config?.robot;
		if ( base ) {
			this.updateBaseMarker();
			this.baseTransform.attach( this.baseMarker );
			this.baseTransform.setMode( tool === 'base-move' ? 'translate' : 'rotate' );
			this.baseTransform.size = 0.9;
			this.baseTransform.enabled = true;
			this.baseGizmo.visible = true;
		} else {
			this.baseTransform.detach();
			this.baseTransform.enabled = false;
			this.baseGizmo.visible = false;
		}
		const gizmo = tool === 'move' || tool === 'rotate';
		if ( gizmo && this.model.cad ) {
			this.placeHandle();
			this.transform.attach( this.handle );
			this.transform.setMode( tool === 'move' ? 'translate' : 'rotate' );
			this.transform.size = 0.9;
			this.transform.enabled = true;
			this.gizmo.visible = true;
		} else {
			this.transform.detach();
			this.transform.enabled = false;
			this.gizmo.visible = false;
		}
		this.canvas.style.cursor = tool === 'add' || tool === 'retap' || tool === 'follow' || tool === 'three' ? 'crosshair' : '';
		this.requestRender();
	}

	pointerDown( e ) {
		this.pointers.set( e.pointerId, { x: e.clientX, y: e.clientY, t: performance.now(), gizmo: ( this.transform.enabled && this.transform.axis !== null ) || ( this.baseTransform.enabled && this.baseTransform.axis !== null ) } );
		if ( this.pointers.size > 1 ) this.multiTouch = true;
	}

	pointerUp( e ) {
		const start = this.pointers.get( e.pointerId );
		this.pointers.delete( e.pointerId );
		const multi = this.multiTouch;
		if ( this.pointers.size === 0 ) this.multiTouch = false;
		if ( ! start || multi || start.gizmo || this.transform.dragging || this.baseTransform.dragging ) return;
		if ( e.pointerType === 'mouse' && e.button !== 0 ) return;
		const moved = Math.hypot( e.clientX - start.x, e.clientY - start.y );
		const slop = e.pointerType === 'touch' ? 12 : 5;
		if ( moved > slop || performance.now() - start.t > 1000 ) return;
		this.tap( e.clientX, e.clientY );
	}

	/** The camera ray through a pixel of the canvas, robot frame. */
	rayAt( clientX, clientY ) {
		const rect = this.canvas.getBoundingClientRect();
		const ndc = new THREE.Vector2(
			( ( clientX - rect.left ) / rect.width ) * 2 - 1,
			- ( ( clientY - rect.top ) / rect.height ) * 2 + 1,
		);
		this.camera.updateMatrixWorld( true );
		this.raycaster.setFromCamera( ndc, this.camera );
		return this.raycaster.ray;
	}

	/** A tap: on a point's marker it selects that point, in every mode (never moves or adds);
	 * elsewhere it adds or moves a point when that mode is on, else it clears the selection. */
	tap( clientX, clientY ) {
		const ray = this.rayAt( clientX, clientY );
		const editing = this.model.tool === 'add' || this.model.tool === 'retap' || this.model.tool === 'follow' || this.model.tool === 'three';
		this.cadGroup.updateMatrixWorld( true );
		const hit = this.model.layers.points ? this.raycaster.intersectObjects( this.pickables, false )[ 0 ] : undefined;
		if ( hit ) {
			this.handlers.onPick( hit.object.userData.index );
			return;
		}
		if ( ! editing ) {
			this.model.select( - 1 );
			return;
		}
		this.handlers.onTap( { origin: ray.origin.toArray(), direction: ray.direction.toArray() } );
	}

	/** Where a point of the CAD frame (placed at the display pose) appears on the canvas, in
	 * client pixels; for tests and hints. */
	screenOf( pointInCad ) {
		const p = new THREE.Vector3().fromArray( pointInCad ).applyMatrix4( new THREE.Matrix4().fromArray( this.model.displayPose ) );
		this.camera.updateMatrixWorld( true );
		p.project( this.camera );
		const rect = this.canvas.getBoundingClientRect();
		return [ rect.left + ( p.x + 1 ) / 2 * rect.width, rect.top + ( 1 - p.y ) / 2 * rect.height ];
	}

	/** Fits the camera to the part and the scan (and the robot when drawn), keeping its
	 * direction. Returns the new view. */
	fit() {
		const box = new THREE.Box3();
		if ( this.cadMesh ) {
			this.cadGroup.updateMatrixWorld( true );
			box.expandByObject( this.cadMesh );
		}
		if ( this.scanPoints ) box.expandByObject( this.scanPoints );
		// The robot drawn at a target (Robot panel): its base and arm too.
		if ( this.robotArm.children.length ) box.expandByObject( this.robotArm );
		if ( box.isEmpty() ) return null;
		const sphere = box.getBoundingSphere( new THREE.Sphere() );
		const dir = new THREE.Vector3().subVectors( this.orbit.target, this.camera.position ).normalize();
		if ( dir.lengthSq() === 0 ) dir.set( - 1, 1, - 1 ).normalize();
		const fov = THREE.MathUtils.degToRad( this.camera.fov );
		const fitFov = Math.min( fov, 2 * Math.atan( Math.tan( fov / 2 ) * this.camera.aspect ) );
		const distance = sphere.radius / Math.sin( fitFov / 2 ) * 1.05;
		const eye = sphere.center.clone().addScaledVector( dir, - distance );
		const base = this.model.view ?? this.defaultViewSize();
		return {
			...base,
			eye: eye.toArray(),
			target: sphere.center.toArray(),
			up: this.camera.up.toArray(),
			fov_y_deg: this.camera.fov,
			near: Math.max( 0.1, Math.floor( ( distance - sphere.radius ) * 0.5 ) ),
			far: Math.ceil( distance + sphere.radius + 100 ),
		};
	}

	/** The GPU depth buffer of the CAD at `pose` seen from `view`. */
	depthFor( view, pose ) {
		if ( ! this.cadMesh ) throw new Error( 'no CAD model is loaded' );
		return renderDepth( this.renderer, this.cadMesh.geometry, pose, view );
	}

	/** Saves a PNG of the view. */
	snapshot() {
		this.renderer.render( this.scene, this.camera );
		return this.canvas.toDataURL( 'image/png' );
	}
}
