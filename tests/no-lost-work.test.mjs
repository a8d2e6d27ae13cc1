// No lost work: the job is saved on the device on every change. The tab is closed in the
// middle of a job (right after the last edit, before the autosave's debounce) and opened
// again: files, points, selection, placement, thresholds, view and undo history are back
// exactly, and the restored job registers to GO with the CLI's bytes for the saved job. A
// verdict survives a reload with the job, its exports byte for byte. Bad files (CAD, scan,
// job) leave the open job, its verdict and the saved copy as they were.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, download, runCli, assertClean, closePage, SAMPLE, OUTPUT } from './helpers.mjs';

let app;

before( async () => {
	app = await openApp();
	await waitForSample( app.page );
} );

after( async () => {
	if ( app ) {
		if ( process.env.WELDPATH_E2E_LOGS ) console.log( app.logs.join( '\n' ) );
		await app.close();
	}
} );

afterEach( () => assertClean( app ) );

const button = ( name ) => app.page.getByRole( 'button', { name, exact: true } );

/** Everything the job is: the model's saved form, the files' hashes and names. */
function jobState( page ) {
	return page.evaluate( () => {
		const m = window.weldpath.model;
		const { verdict, ...json } = m.toJSON();
		return {
			...json,
			cad: { name: m.cad?.name, sha256: m.cad?.sha256 },
			scan: { name: m.scan?.name, sha256: m.scan?.sha256, sources: m.scan?.sources.map( ( s ) => s.name ) },
			camera: window.weldpath.viewer.viewFromCamera(),
		};
	} );
}

async function waitForRestored( page ) {
	await page.waitForSelector( 'html[data-restored="yes"]', { timeout: 120_000 } );
	await page.waitForFunction( () => window.weldpath.model.tagged?.points.length === window.weldpath.model.clicks.length, null, { timeout: 30_000 } );
}

let expected;

test( 'the tab is closed in the middle of a job; reopening it restores everything exactly', async () => {
	let page = app.page;
	// Delete the second point, place the part, tighten a threshold (three undo steps).
	await page.locator( '#points li' ).nth( 1 ).getByRole( 'button' ).click();
	await button( 'Delete point' ).click();
	await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 4 );
	await page.getByLabel( 'Placement x (mm)', { exact: true } ).fill( '2' );
	await page.getByLabel( 'Placement rz (deg)', { exact: true } ).fill( '1' );
	await button( 'Apply placement' ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 12 ] === 2 );
	const limit = page.getByLabel( 'Global RMSE limit (mm)', { exact: true } );
	await limit.fill( '0.4' );
	await limit.press( 'Enter' );
	await page.waitForFunction( () => window.weldpath.model.config.thresholds.global_mm === 0.4 );
	// Orbit the view a little (a mouse drag on the canvas), then select the first point.
	const box = await page.locator( 'canvas' ).boundingBox();
	await page.mouse.move( box.x + box.width * 0.7, box.y + box.height * 0.7 );
	await page.mouse.down();
	await page.mouse.move( box.x + box.width * 0.6, box.y + box.height * 0.65, { steps: 5 } );
	await page.mouse.up();
	await page.locator( '#points li' ).nth( 0 ).getByRole( 'button' ).click();
	expected = await jobState( page );
	assert.equal( expected.clicks.length, 4 );
	assert.equal( expected.selected, 0 );
	assert.equal( expected.history.undos.length, 3 );

	// Closed at once: the last edits are still inside the autosave's debounce (pagehide saves).
	const pending = await page.evaluate( () => window.weldpath.autosave.timer !== null );
	console.log( `# closing the tab with a save pending: ${pending}` );
	await closePage( app, page );
	page = await app.newPage();
	await waitForRestored( page );
	const restored = await jobState( page );
	assert.deepEqual( restored, expected, 'files, points, selection, placement, settings, view and history' );
	assert.equal( await page.locator( '#points li' ).count(), 4 );
	assert.equal( await page.getByLabel( 'Global RMSE limit (mm)', { exact: true } ).inputValue(), '0.4' );
	assert.equal( await page.getByLabel( 'Placement x (mm)', { exact: true } ).inputValue(), '2' );
	assert.equal( await page.locator( '#points li button' ).nth( 0 ).getAttribute( 'aria-pressed' ), 'true' );
	assert.match( await page.getByRole( 'alert' ).innerText(), /restored/ );
	await page.screenshot( { path: join( OUTPUT, 'restored.png' ) } );

	// The undo history came back too.
	await button( 'Undo' ).click();
	await page.waitForFunction( () => window.weldpath.model.config.thresholds.global_mm === 0.5 );
	await button( 'Redo' ).click();
	await page.waitForFunction( () => window.weldpath.model.config.thresholds.global_mm === 0.4 );
} );

test( 'the restored job registers to GO; the CLI with its saved job writes the same bytes', async () => {
	const page = app.page;
	await button( 'Register' ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const rapid = await download( page, 'Export RAPID' );
	const saved = await download( page, 'Save job' );
	const jobPath = join( OUTPUT, 'restored-job.json' );
	writeFileSync( jobPath, saved.text );
	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: jobPath } );
	assert.equal( xml.text, cli.xml, 'XML: browser (restored job) and CLI' );
	assert.equal( rapid.text, cli.rapid, 'RAPID: browser (restored job) and CLI' );
	expected = { ...await jobState( page ), xml: xml.text };
} );

test( 'bad files leave the open job, its verdict and the saved copy as they were', async () => {
	const page = app.page;
	const alert = page.getByRole( 'alert' );
	const { xml, ...before } = expected;
	const bad = [
		[ 'CAD model', { name: 'bracket.stl', mimeType: 'model/stl', buffer: Buffer.from( 'solid bracket\nfacet normal 0 0 1\n' ) } ],
		[ 'Scan', { name: 'broken.ply', mimeType: 'application/octet-stream', buffer: Buffer.from( 'ply\nformat ascii 1.0\nelement vertex 1000\nproperty float x\nend_header\n1\n2\n' ) } ],
		[ 'Job', { name: 'broken-job.json', mimeType: 'application/json', buffer: Buffer.from( '{"weldpath_job": 1, "clicks": [' ) } ],
		[ 'CAD model', { name: 'empty.obj', mimeType: 'text/plain', buffer: Buffer.alloc( 0 ) } ],
	];
	for ( const [ label, file ] of bad ) {
		await page.getByLabel( label, { exact: true } ).setInputFiles( file );
		await alert.filter( { hasText: file.name } ).waitFor( { timeout: 30_000 } );
		await page.waitForFunction( () => window.weldpath.model.busy === null );
		assert.deepEqual( await jobState( page ), before, `after ${file.name}` );
		assert.match( await page.getByRole( 'status' ).innerText(), /^GO\b/, `the verdict stays after ${file.name}` );
	}
	// One good and one bad patch at once: nothing of it is taken.
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( [ { name: 'scan.ply', mimeType: 'application/octet-stream', buffer: readFileSync( join( SAMPLE, 'scan.ply' ) ) }, { name: 'broken.xyz', mimeType: 'text/plain', buffer: Buffer.from( '1 2 3\n4 five 6\n' ) } ] );
	await alert.filter( { hasText: 'broken.xyz' } ).waitFor( { timeout: 30_000 } );
	await page.waitForFunction( () => window.weldpath.model.busy === null );
	assert.deepEqual( await jobState( page ), before );
	assert.equal( ( await download( page, 'Export XML' ) ).text, xml, 'the same XML as before the bad files' );
	await page.screenshot( { path: join( OUTPUT, 'bad-file-kept.png' ) } );
} );

test( 'after a reload the verdict is back with the job (issue 12), which is the one before the bad files', async () => {
	const { xml, ...before } = expected;
	await closePage( app );
	const page = await app.newPage();
	await waitForRestored( page );
	assert.deepEqual( await jobState( page ), before );
	await page.waitForFunction( () => window.weldpath.model.verdict?.restored === true, null, { timeout: 30_000 } );
	const status = await page.getByRole( 'status' ).innerText();
	assert.match( status, /^GO\b/ );
	assert.match( status, /Restored from this device with the job/ );
	await page.getByRole( 'status' ).scrollIntoViewIfNeeded();
	await page.screenshot( { path: join( OUTPUT, 'restored-verdict.png' ) } );
	assert.equal( await button( 'Export XML' ).isEnabled(), true, 'export without registering again' );
	assert.equal( ( await download( page, 'Export XML' ) ).text, xml );
	await button( 'Register' ).click();
	// The restored GO stands until visibility is computed again: wait for the new verdict, not
	// that one (waitForVerdict alone could read the panel while it is being cleared).
	await page.waitForFunction( () => window.weldpath.model.verdict !== null && ! window.weldpath.model.verdict.restored, null, { timeout: 180_000 } );
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	assert.equal( ( await download( page, 'Export XML' ) ).text, xml );
} );

test( '"New job" forgets the saved job; "Open sample" brings the sample back', async () => {
	let page = app.page;
	page.once( 'dialog', ( d ) => d.accept() );
	await button( 'New job' ).click();
	await page.waitForFunction( () => window.weldpath.model.cad === null && window.weldpath.model.scan === null && window.weldpath.model.clicks.length === 0 );
	await page.evaluate( () => window.weldpath.autosave.idle() );
	await closePage( app );
	page = await app.newPage();
	await page.waitForSelector( 'html[data-started]', { timeout: 60_000 } );
	assert.equal( await page.evaluate( () => window.weldpath.model.cad ), null, 'the new (empty) job is what comes back' );
	assert.match( await page.locator( '#cad-info' ).innerText(), /no CAD model/ );
	await button( 'Open sample' ).click();
	await waitForSample( page );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
} );
