// The GPU depth pass for visibility (the paper's eq. 11 on the GPU): the CAD placed at a pose,
// seen from a view, rendered into a 32-bit float depth texture at the view's size, copied by a
// fullscreen pass into a float colour target and read back. The result is what the core's
// DepthBuffer expects: width * height window depths in [0, 1], row 0 at the bottom (readPixels
// order), 1 where nothing was drawn.

import * as THREE from 'three';

const COPY_VERTEX = /* glsl */`
in vec3 position;
void main() {
	gl_Position = vec4( position.xy, 0.0, 1.0 );
}`;

const COPY_FRAGMENT = /* glsl */`
precision highp float;
precision highp sampler2D;
uniform sampler2D depthTexture;
out vec4 outColor;
void main() {
	float depth = texelFetch( depthTexture, ivec2( gl_FragCoord.xy ), 0 ).r;
	outColor = vec4( depth, 0.0, 0.0, 1.0 );
}`;

/** A three.js camera that is exactly a job view: eye, target, up, vertical fov, the view's
 * aspect, near and far (OpenGL conventions, like the core's View::clip_from_robot). */
export function cameraForView( view ) {
	const camera = new THREE.PerspectiveCamera( view.fov_y_deg, view.width / view.height, view.near, view.far );
	camera.up.fromArray( view.up );
	camera.position.fromArray( view.eye );
	camera.lookAt( new THREE.Vector3().fromArray( view.target ) );
	camera.updateMatrixWorld( true );
	camera.updateProjectionMatrix();
	return camera;
}

/** projectionMatrix * matrixWorldInverse of a camera, 16 numbers column-major. */
export function clipFromRobot( camera ) {
	return new THREE.Matrix4().multiplyMatrices( camera.projectionMatrix, camera.matrixWorldInverse ).toArray();
}

/**
 * Renders `geometry` placed at `pose` (column-major robot_from_cad) from `view` and reads the
 * depth back. Returns {depth: Float32Array, width, height, clipFromRobot}.
 */
export function renderDepth( renderer, geometry, pose, view ) {
	const { width, height } = view;
	const camera = cameraForView( view );

	const depthTexture = new THREE.DepthTexture( width, height, THREE.FloatType );
	const target = new THREE.WebGLRenderTarget( width, height, { depthBuffer: true, depthTexture } );
	const copy = new THREE.WebGLRenderTarget( width, height, {
		type: THREE.FloatType, format: THREE.RGBAFormat, depthBuffer: false,
		minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter,
	} );

	const scene = new THREE.Scene();
	const material = new THREE.MeshBasicMaterial( { side: THREE.DoubleSide } );
	const mesh = new THREE.Mesh( geometry, material );
	mesh.matrixAutoUpdate = false;
	mesh.matrix.fromArray( pose );
	mesh.frustumCulled = false;
	scene.add( mesh );

	const copyMaterial = new THREE.RawShaderMaterial( {
		glslVersion: THREE.GLSL3,
		vertexShader: COPY_VERTEX,
		fragmentShader: COPY_FRAGMENT,
		uniforms: { depthTexture: { value: depthTexture } },
		depthTest: false,
		depthWrite: false,
	} );
	const quadGeometry = new THREE.PlaneGeometry( 2, 2 );
	const quad = new THREE.Mesh( quadGeometry, copyMaterial );
	quad.frustumCulled = false;
	const copyScene = new THREE.Scene();
	copyScene.add( quad );
	const copyCamera = new THREE.OrthographicCamera( - 1, 1, 1, - 1, 0, 1 );

	const previous = renderer.getRenderTarget();
	const previousClear = renderer.getClearColor( new THREE.Color() );
	const previousAlpha = renderer.getClearAlpha();
	const rgba = new Float32Array( width * height * 4 );
	try {
		renderer.setClearColor( 0x000000, 0 );
		renderer.setRenderTarget( target );
		renderer.clear( true, true, true );
		renderer.render( scene, camera );
		renderer.setRenderTarget( copy );
		renderer.clear( true, false, false );
		renderer.render( copyScene, copyCamera );
		renderer.readRenderTargetPixels( copy, 0, 0, width, height, rgba );
	} finally {
		renderer.setRenderTarget( previous );
		renderer.setClearColor( previousClear, previousAlpha );
		target.dispose();
		depthTexture.dispose();
		copy.dispose();
		material.dispose();
		copyMaterial.dispose();
		quadGeometry.dispose();
	}
	const depth = new Float32Array( width * height );
	for ( let i = 0; i < depth.length; i ++ ) depth[ i ] = rgba[ 4 * i ];
	return { depth, width, height, clipFromRobot: clipFromRobot( camera ) };
}
