// A crashed core loses nothing: a real panic inside the wasm (the worker's test hook makes the
// next call of a method panic, as a bug would), or a worker that fails outright, shows the
// core's message, starts a new worker and reopens the job in it (files, settings, points,
// placement); registering again gives GO and the CLI's bytes.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, download, runCli, assertClean, SAMPLE, OUTPUT } from './helpers.mjs';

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

/** The job as the page holds it: files, points, placement, settings. */
function job( page ) {
	return page.evaluate( () => {
		const m = window.weldpath.model;
		return { cad: m.cad?.sha256, scan: m.scan?.sha256, clicks: m.clicks, pose: m.pose, config: m.config, view: m.view };
	} );
}

async function waitForRestart( page, n ) {
	await page.waitForFunction( ( k ) => window.weldpath.client.restarts === k, n, { timeout: 60_000 } );
	await page.getByRole( 'alert' ).filter( { hasText: /restarted and your job reopened/ } ).waitFor( { timeout: 60_000 } );
}

test( 'a panic in the core during registration: message, new worker, job kept, GO on the next try', async () => {
	const page = app.page;
	// A placement and a threshold of the user's own, to see that they survive.
	await page.getByLabel( 'Placement x (mm)', { exact: true } ).fill( '1' );
	await button( 'Apply placement' ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 12 ] === 1 );
	const limit = page.getByLabel( 'Local RMSE limit (mm)', { exact: true } );
	await limit.fill( '0.45' );
	await limit.press( 'Enter' );
	await page.waitForFunction( () => window.weldpath.model.config.thresholds.local_mm === 0.45 );
	const before = await job( page );
	await page.evaluate( () => {
		window.__firstWorker = window.weldpath.client.worker;
	} );

	await page.evaluate( () => window.weldpath.client.crashForTest( 'register' ) );
	await button( 'Register' ).click();
	// The core's own panic message reaches the user, then the restart is announced.
	await waitForRestart( page, 1 );
	const text = await page.getByRole( 'alert' ).innerText();
	assert.match( text, /panic for the crash-recovery test/, text );
	await page.screenshot( { path: join( OUTPUT, 'recovery-message.png' ) } );
	assert.ok( await page.evaluate( () => window.weldpath.client.worker !== window.__firstWorker ), 'a new worker' );
	assert.deepEqual( await job( page ), before, 'files, points, placement and settings are kept' );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
	assert.doesNotMatch( await page.getByRole( 'status' ).innerText(), /\bGO\b/, 'no verdict from the crashed core' );

	await button( 'Register' ).click();
	const verdict = await waitForVerdict( page );
	assert.match( verdict, /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const rapid = await download( page, 'Export RAPID' );
	const saved = await download( page, 'Save job' );
	const jobPath = join( OUTPUT, 'recovery-job.json' );
	writeFileSync( jobPath, saved.text );
	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: jobPath } );
	assert.equal( xml.text, cli.xml, 'the restarted core writes the CLI\'s XML' );
	assert.equal( rapid.text, cli.rapid );
} );

test( 'a panic while a new CAD model loads: the open job stays', async () => {
	const page = app.page;
	const before = await job( page );
	await page.evaluate( () => window.weldpath.client.crashForTest( 'loadCad' ) );
	await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( join( SAMPLE, 'tjoint.glb' ) );
	await waitForRestart( page, 2 );
	assert.deepEqual( await job( page ), before );
	assert.match( await page.locator( '#cad-info' ).innerText(), /tjoint\.stl/ );
	// The new core has no verdict: the page does not claim one.
	assert.equal( await button( 'Export XML' ).isDisabled(), true );
	await button( 'Register' ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
} );

test( 'a worker that fails outright is replaced the same way', async () => {
	const page = app.page;
	const before = await job( page );
	await page.evaluate( () => window.weldpath.client.crashForTest( 'uncaught' ) );
	await waitForRestart( page, 3 );
	assert.deepEqual( await job( page ), before );
	await button( 'Register' ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	await page.screenshot( { path: join( OUTPUT, 'recovery-go.png' ) } );
} );
