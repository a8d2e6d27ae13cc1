// Reviewing a plan: move a point by tapping it anew, compare before and after registration,
// see the weld points moved onto the scan (the paper's Fig. 5), and follow the progress of
// reading a large scan file.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, OUTPUT, assertClean } from './helpers.mjs';

let app;

before( async () => {
	app = await openApp( { touch: true } );
	await waitForSample( app.page );
} );

after( async () => {
	if ( app ) await app.close();
} );

// Every step: nothing left the origin, nothing was sent, no CSP violation.
afterEach( () => assertClean( app ) );

const button = ( name ) => app.page.getByRole( 'button', { name, exact: true } );

test( '"Move point": a tap moves the selected point, one undo step', async () => {
	const page = app.page;
	const before = await page.locator( '#points li' ).allInnerTexts();
	await page.locator( '#points li' ).nth( 1 ).getByRole( 'button' ).click();
	await button( 'Move point' ).click();
	assert.equal( await button( 'Move point' ).getAttribute( 'aria-pressed' ), 'true' );
	const [ sx, sy ] = await page.evaluate( () => window.weldpath.viewer.screenOf( [ - 30, 8, 13 ] ) );
	await page.touchscreen.tap( sx, sy );
	await page.waitForFunction( () => /Point 2: -3\d\./.test( document.querySelectorAll( '#points li' )[ 1 ]?.innerText ?? '' ), null, { timeout: 30_000 } );
	const after = await page.locator( '#points li' ).allInnerTexts();
	assert.equal( after.length, before.length, 'no point added' );
	assert.notEqual( after[ 1 ], before[ 1 ] );
	assert.equal( after[ 0 ], before[ 0 ] );
	// Move point moves one point and ends (issue 13).
	assert.equal( await button( 'Move point' ).getAttribute( 'aria-pressed' ), 'false' );
	await button( 'Undo' ).click();
	await page.waitForFunction( ( t ) => document.querySelectorAll( '#points li' )[ 1 ]?.innerText === t, before[ 1 ], { timeout: 30_000 } );
} );

test( 'after registration: translated weld points shown, before / after toggle', async () => {
	const page = app.page;
	await button( 'Register' ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /^GO\b/ );
	const state = () => page.evaluate( () => ( {
		pose: Array.from( window.weldpath.viewer.cadGroup.matrix.elements ),
		welds: window.weldpath.viewer.weldMarkers.children.filter( ( c ) => c.isMesh ).length,
	} ) );
	const after = await state();
	assert.equal( after.welds, 5, 'one marker per translated weld point' );
	await button( 'Show before' ).click();
	assert.equal( await button( 'Show before' ).getAttribute( 'aria-pressed' ), 'true' );
	const before = await state();
	assert.equal( before.welds, 0 );
	const moved = Math.hypot( after.pose[ 12 ] - before.pose[ 12 ], after.pose[ 13 ] - before.pose[ 13 ], after.pose[ 14 ] - before.pose[ 14 ] );
	assert.ok( moved > 1, `the registered pose differs from the placement (${moved.toFixed( 2 )} mm)` );
	await page.screenshot( { path: join( OUTPUT, 'review-before.png' ) } );
	await button( 'Show before' ).click();
	assert.equal( ( await state() ).welds, 5 );
	await page.screenshot( { path: join( OUTPUT, 'review-after.png' ) } );
} );

test( 'reading a large scan shows its progress', async () => {
	const page = app.page;
	// A 4 MB point list: a plane of 250 000 points (test data, written by the test).
	const lines = [];
	for ( let i = 0; i < 250_000; i ++ ) lines.push( `${( i % 500 ) * 0.5} ${Math.floor( i / 500 ) * 0.5} 0.0` );
	const buffer = Buffer.from( lines.join( '\n' ) + '\n' );
	await page.evaluate( () => {
		window.__readTexts = [];
		const text = document.getElementById( 'progress-text' );
		new MutationObserver( () => window.__readTexts.push( text.textContent ) ).observe( text, { childList: true, characterData: true, subtree: true } );
	} );
	// The open scan has a verdict: the page asks before replacing it (issue 13).
	let asked = null;
	page.once( 'dialog', ( d ) => {
		asked = d.message();
		d.accept();
	} );
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( { name: 'plane.xyz', mimeType: 'text/plain', buffer } );
	await page.waitForFunction( () => /plane\.xyz: 250,000 points/.test( document.getElementById( 'scan-info' ).innerText ), null, { timeout: 60_000 } );
	const texts = await page.evaluate( () => window.__readTexts );
	assert.ok( texts.some( ( t ) => /Reading plane\.xyz/.test( t ) ), texts.join( ' | ' ) );
	assert.match( asked, /^Open plane\.xyz as the scan\?/ );
} );
