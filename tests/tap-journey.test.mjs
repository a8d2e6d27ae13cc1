// Tapping a path by touch: clear the sample's points, turn on "Add points", tap three points
// on the fillet bead, undo / redo, reorder and delete, register to GO, export, then save the
// job and check that `weldpath plan` with the saved job writes the browser's XML byte for byte.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { openApp, waitForSample, download, runCli, waitForVerdict, parseXml, foreignRequests, SAMPLE, OUTPUT, assertClean } from './helpers.mjs';

let app;

before( async () => {
	app = await openApp( { touch: true } );
	await waitForSample( app.page );
} );

after( async () => {
	if ( app ) {
		if ( process.env.WELDPATH_E2E_LOGS ) console.log( app.logs.join( '\n' ) );
		await app.close();
	}
} );

// Every step: nothing left the origin, nothing was sent, no CSP violation.
afterEach( () => assertClean( app ) );

/** Screen position of a point of the CAD frame (the sample's T-joint at its placement). */
function screenOf( page, point ) {
	return page.evaluate( ( p ) => window.weldpath.viewer.screenOf( p ), point );
}

const button = ( name ) => app.page.getByRole( 'button', { name, exact: true } );
const points = () => app.page.locator( '#points li' );

async function waitForPoints( n ) {
	await app.page.waitForFunction( ( k ) => document.querySelectorAll( '#points li' ).length === k, n, { timeout: 30_000 } );
}

test( 'taps with "Add points" on add points; undo, redo, reorder, delete', async () => {
	const page = app.page;
	await button( 'Clear points' ).click();
	await waitForPoints( 0 );
	await button( 'Add points' ).click();
	assert.equal( await button( 'Add points' ).getAttribute( 'aria-pressed' ), 'true' );
	// The middle of the +y fillet bead's sloped face (web 10 thick, 6 mm legs, base 10 thick).
	for ( const x of [ - 40, - 10, 20, 45 ] ) {
		const [ sx, sy ] = await screenOf( page, [ x, 8, 13 ] );
		await page.touchscreen.tap( sx, sy );
		await page.waitForTimeout( 150 );
	}
	await waitForPoints( 4 );
	// A tap beside the part adds nothing.
	await page.touchscreen.tap( 40, 680 );
	await page.waitForTimeout( 400 );
	assert.equal( await points().count(), 4 );
	await page.getByRole( 'alert' ).filter( { hasText: /not on the part/ } ).waitFor( { timeout: 10_000 } );

	await button( 'Undo' ).click();
	await waitForPoints( 3 );
	await button( 'Redo' ).click();
	await waitForPoints( 4 );
	// Select the last point, move it earlier, then delete it: three left, in x order.
	await points().nth( 3 ).getByRole( 'button' ).click();
	await button( 'Move point earlier' ).click();
	await page.waitForFunction( () => document.querySelectorAll( '#points li button' )[ 2 ]?.getAttribute( 'aria-pressed' ) === 'true' );
	await button( 'Delete point' ).click();
	await waitForPoints( 3 );
	await button( 'Add points' ).click();
	await page.waitForTimeout( 300 );
	await page.screenshot( { path: join( OUTPUT, 'tap-points.png' ) } );
	const labels = await points().allInnerTexts();
	const xs = labels.map( ( t ) => Number( /Point \d+: (-?[\d.]+)/.exec( t )[ 1 ] ) );
	assert.deepEqual( xs.map( ( x ) => Math.sign( x ) ), [ - 1, - 1, 1 ], labels.join( ' | ' ) );
} );

test( 'register the tapped path: GO; exports; the saved job gives the CLI the same XML', async () => {
	const page = app.page;
	await button( 'Register' ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /\bGO\b/ );
	assert.doesNotMatch( text, /NO-GO/ );
	const xml = await download( page, 'Export XML' );
	const parsed = parseXml( xml.text );
	assert.equal( parsed.registration.verdict, 'go' );
	assert.equal( parsed.points, 3 );
	const rapid = await download( page, 'Export RAPID' );
	assert.match( rapid.text, /MODULE WeldPath_tjoint/ );
	const job = await download( page, 'Save job' );
	assert.equal( job.name, 'tjoint-job.json' );
	const saved = JSON.parse( job.text );
	assert.equal( saved.weldpath_job, 1 );
	assert.equal( saved.clicks.length, 3 );
	assert.equal( saved.initial_pose.length, 16 );
	assert.equal( saved.view.width, 1024 );
	const jobPath = join( OUTPUT, 'tap-job.json' );
	writeFileSync( jobPath, job.text );
	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: jobPath } );
	assert.equal( xml.text, cli.xml, 'the CLI with the saved job writes the browser\'s XML' );
	assert.equal( rapid.text, cli.rapid );
	await page.screenshot( { path: join( OUTPUT, 'tap-go.png' ) } );
	assert.deepEqual( foreignRequests( app.requests, app.origin ), [] );
} );

test( 'editing a threshold re-checks: NO-GO names the failed check; undo restores GO', async () => {
	const page = app.page;
	const limit = page.getByLabel( 'Global RMSE limit (mm)', { exact: true } );
	await limit.fill( '0.0001' );
	await limit.press( 'Enter' );
	await limit.blur();
	await page.waitForFunction( () => /NO-GO/.test( document.querySelector( '[role=status]' ).innerText ), null, { timeout: 30_000 } );
	assert.match( await page.getByRole( 'status' ).innerText(), /global RMSE .* above the threshold/ );
	assert.equal( await button( 'Export XML' ).isDisabled(), true );
	await button( 'Undo' ).click();
	await page.waitForFunction( () => /^GO\b/.test( document.querySelector( '[role=status]' ).innerText ), null, { timeout: 30_000 } );
	assert.equal( await button( 'Export XML' ).isDisabled(), false );
} );

test( 'a numeric placement moves the part; the saved job carries it and the CLI agrees', async () => {
	const page = app.page;
	await page.getByLabel( 'Placement x (mm)', { exact: true } ).fill( '3' );
	await page.getByLabel( 'Placement rz (deg)', { exact: true } ).fill( '1.5' );
	await button( 'Apply placement' ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 12 ] === 3 && window.weldpath.model.verdict === null );
	await button( 'Register' ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const job = await download( page, 'Save job' );
	const saved = JSON.parse( job.text );
	assert.equal( saved.initial_pose[ 3 ], 3, 'row-major: x translation is the 4th number' );
	const jobPath = join( OUTPUT, 'tap-job-placed.json' );
	writeFileSync( jobPath, job.text );
	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: jobPath } );
	assert.equal( xml.text, cli.xml );
	await button( 'Undo' ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 12 ] === 0 );
} );
