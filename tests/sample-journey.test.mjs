// The welder's journey on the sample job: the page opens the sample (CAD, scan, job) from its
// own origin, computes visibility on the GPU, registers, shows GO and exports the same XML and
// RAPID bytes as `weldpath plan` on the same files and job. Also measures (prints, does not
// assert) load time, registration time against the CLI, frame rate while registering and the
// wasm's size.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync } from 'node:fs';
import { gzipSync } from 'node:zlib';
import { join } from 'node:path';
import {
	openApp, waitForSample, foreignRequests, download, runCli, waitForVerdict, startFrameCounter,
	parseXml, assertClean, SAMPLE, DIST, OUTPUT,
} from './helpers.mjs';

let app;
const figures = {};

before( async () => {
	app = await openApp();
} );

after( async () => {
	if ( app ) {
		if ( process.env.WELDPATH_E2E_LOGS ) console.log( app.logs.join( '\n' ) );
		await app.close();
	}
	console.log( `# figures: ${JSON.stringify( figures )}` );
	writeFileSync( join( OUTPUT, 'figures-sample.json' ), JSON.stringify( figures, null, 2 ) );
} );

// Every step: nothing left the origin, nothing was sent, no CSP violation.
afterEach( () => assertClean( app ) );

test( 'the sample job opens on first load', async () => {
	await waitForSample( app.page );
	figures.loadToSampleMs = Date.now() - app.t0;
	figures.sampleShownPageMs = Math.round( await app.page.evaluate( () => window.weldpath.timings.sampleShownMs ) );
	console.log( `# load to sample shown: ${figures.loadToSampleMs} ms (page clock ${figures.sampleShownPageMs} ms)` );
	const points = app.page.locator( '#points li' );
	assert.equal( await points.count(), 5, 'the job\'s five clicks are points' );
	assert.match( await app.page.locator( '#cad-info' ).innerText(), /tjoint\.stl/ );
	assert.match( await app.page.locator( '#scan-info' ).innerText(), /scan\.ply/ );
	assert.equal( await app.page.locator( 'canvas' ).count(), 1, 'one canvas' );
	const status = await app.page.getByRole( 'status' ).innerText();
	assert.doesNotMatch( status, /\bGO\b/, 'no verdict before registration' );
} );

test( 'three.js camera matches the core\'s view conventions; GPU and CPU visibility agree', async () => {
	const { three, core } = await app.page.evaluate( () => window.weldpath.clipMatrices() );
	const diff = Math.max( ...three.map( ( v, i ) => Math.abs( v - core[ i ] ) ) );
	assert.ok( diff < 1e-9, `clip_from_robot differs by ${diff}` );
	const agreement = await app.page.evaluate( () => window.weldpath.visibilityAgreement() );
	figures.gpuCpuAgreement = agreement;
	console.log( `# GPU/CPU visibility agreement: ${( agreement * 100 ).toFixed( 3 )} % of samples` );
	assert.ok( agreement >= 0.99, `agreement ${agreement}` );
} );

test( 'compute visibility, register: GO', async () => {
	const page = app.page;
	await page.getByRole( 'button', { name: 'Compute visibility', exact: true } ).click();
	await page.locator( '#visibility-info' ).filter( { hasText: /visible samples/ } ).waitFor( { timeout: 60_000 } );
	await page.waitForTimeout( 300 );
	await page.screenshot( { path: join( OUTPUT, 'sample-visibility.png' ) } );

	const idle = await startFrameCounter( page );
	await page.waitForTimeout( 1500 );
	figures.fpsIdle = Number( ( await idle() ).fps.toFixed( 1 ) );
	figures.renderMs = Number( ( await page.evaluate( () => window.weldpath.viewer.renderMs ) ).toFixed( 1 ) );

	const stop = await startFrameCounter( page );
	const t0 = Date.now();
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	const text = await waitForVerdict( page );
	figures.browserRegisterWallMs = Date.now() - t0;
	const frames = await stop();
	figures.fpsWhileRegistering = Number( frames.fps.toFixed( 1 ) );
	const timings = await page.evaluate( () => window.weldpath.timings.register );
	figures.browserRegisterMs = Math.round( timings.ms );
	figures.iterations = timings.iterations;
	console.log( `# browser registration: ${figures.browserRegisterMs} ms for ${timings.iterations} iterations (click to GO ${figures.browserRegisterWallMs} ms); ${figures.fpsWhileRegistering} frames/s while registering (${figures.fpsIdle} idle)` );
	assert.match( text, /\bGO\b/ );
	assert.doesNotMatch( text, /NO-GO/ );
	assert.match( text, /Global RMSE/ );
	await page.locator( '#legend' ).waitFor( { state: 'visible' } );
	await page.waitForTimeout( 300 );
	await page.screenshot( { path: join( OUTPUT, 'sample-go.png' ) } );
} );

test( 'Export XML and Export RAPID give the CLI\'s bytes', async () => {
	const xml = await download( app.page, 'Export XML' );
	const rapid = await download( app.page, 'Export RAPID' );
	assert.equal( xml.name, 'tjoint.xml' );
	assert.equal( rapid.name, 'tjoint.mod' );
	const parsed = parseXml( xml.text );
	assert.ok( parsed.root, '<weldpath> root' );
	assert.equal( parsed.registration.verdict, 'go' );
	assert.equal( parsed.points, 5 );
	assert.equal( parsed.path.count, '5' );

	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: join( SAMPLE, 'job.json' ) } );
	writeFileSync( join( OUTPUT, 'sample-browser.xml' ), xml.text );
	writeFileSync( join( OUTPUT, 'sample-cli.xml' ), cli.xml );
	assert.equal( xml.text, cli.xml, 'the browser\'s XML is the CLI\'s' );
	assert.equal( rapid.text, cli.rapid, 'the browser\'s RAPID is the CLI\'s' );
	figures.cliRegisterMs = Math.round( cli.report.timings.register_s * 1000 );
	figures.cliWallMs = Math.round( cli.wallMs );
	console.log( `# CLI registration: ${figures.cliRegisterMs} ms (whole CLI run ${figures.cliWallMs} ms)` );
} );

test( 'nothing left the page\'s origin', () => {
	const foreign = foreignRequests( app.requests, app.origin );
	assert.deepEqual( foreign, [] );
	assert.ok( app.requests.some( ( u ) => u.endsWith( '/pkg/weldpath_bg.wasm' ) ) );
	assert.ok( app.requests.some( ( u ) => u.endsWith( '/sample/scan.ply' ) ) );
	assert.deepEqual( app.logs.filter( ( l ) => /^(error|pageerror)/.test( l ) ), [] );
} );

test( 'wasm size (measured)', () => {
	const wasm = readFileSync( join( DIST, 'pkg', 'weldpath_bg.wasm' ) );
	figures.wasmBytes = wasm.length;
	figures.wasmGzipBytes = gzipSync( wasm, { level: 9 } ).length;
	console.log( `# wasm: ${( figures.wasmBytes / 1024 ).toFixed( 0 )} KiB raw, ${( figures.wasmGzipBytes / 1024 ).toFixed( 0 )} KiB gzip` );
} );
