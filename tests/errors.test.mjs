// Bad input: the core's message reaches the user (what is wrong, the file name last); the page
// keeps working. Also the online mode: without a CAD model, taps on the scan define the path.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { createHash } from 'node:crypto';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { openApp, waitForVerdict, download, parseXml, SAMPLE, OUTPUT, assertClean } from './helpers.mjs';

let app;

before( async () => {
	app = await openApp( { query: '?sample=0' } );
	await app.page.waitForFunction( () => window.weldpath?.model.config !== null, null, { timeout: 60_000 } );
} );

after( async () => {
	if ( app ) await app.close();
} );

// Every step: nothing left the origin, nothing was sent, no CSP violation.
afterEach( () => assertClean( app ) );

test( 'a broken CAD file gives the core\'s message naming the file', async () => {
	const page = app.page;
	await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( { name: 'bracket.stl', mimeType: 'model/stl', buffer: Buffer.from( 'solid bracket\nfacet normal 0 0 1\n' ) } );
	const alert = page.getByRole( 'alert' );
	await alert.filter( { hasText: /bracket\.stl/ } ).waitFor( { timeout: 30_000 } );
	// What is wrong first (the file name alone would match a loose pattern), the file name last.
	assert.match( await alert.innerText(), /^cannot read STL file\b.* — bracket\.stl$/ );
	await page.getByLabel( 'Job', { exact: true } ).setInputFiles( { name: 'broken-job.json', mimeType: 'application/json', buffer: Buffer.from( '{"weldpath_job": 1,\n "clicks": 7}' ) } );
	await alert.filter( { hasText: /broken-job\.json/ } ).waitFor( { timeout: 30_000 } );
	assert.match( await alert.innerText(), /\bline 2 — broken-job\.json$/ );
} );

test( 'online mode: taps on the scan define the path', async () => {
	const page = app.page;
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( join( SAMPLE, 'scan.ply' ) );
	await page.locator( '#scan-info' ).filter( { hasText: /scan\.ply/ } ).waitFor( { timeout: 60_000 } );
	assert.equal( await page.getByRole( 'button', { name: 'Scanner view', exact: true } ).isDisabled(), true, 'no job: no scanner view' );
	await page.getByRole( 'button', { name: 'Add points', exact: true } ).click();
	const box = await page.locator( 'canvas' ).boundingBox();
	for ( const dx of [ - 40, 0, 40 ] ) {
		await page.mouse.click( box.x + box.width / 2 + dx, box.y + box.height / 2 );
		await page.waitForTimeout( 200 );
	}
	await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 3, null, { timeout: 30_000 } );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /^GO\b/ );
	assert.match( text, /online/ );
	const xml = await download( page, 'Export XML' );
	assert.equal( xml.name, 'scan.xml' );
	const parsed = parseXml( xml.text );
	assert.equal( parsed.points, 3 );
	assert.equal( parsed.registration, null, 'no registration in online mode' );
	// scanSha256 is the SHA-256 of the file as read (README).
	const sha256 = createHash( 'sha256' ).update( readFileSync( join( SAMPLE, 'scan.ply' ) ) ).digest( 'hex' );
	assert.match( xml.text, new RegExp( `scan="scan\\.ply" scanSha256="${sha256}"` ) );
	await page.screenshot( { path: join( OUTPUT, 'online.png' ) } );
} );

test( 'files dropped on the page open by their extension (job, CAD model, scan)', async () => {
	const page = app.page;
	const files = [ 'job.json', 'tjoint.stl', 'scan.ply' ].map( ( name ) => ( { name, data: readFileSync( join( SAMPLE, name ) ).toString( 'base64' ) } ) );
	await page.evaluate( ( list ) => {
		const transfer = new DataTransfer();
		for ( const { name, data } of list ) {
			const bytes = Uint8Array.from( atob( data ), ( c ) => c.charCodeAt( 0 ) );
			transfer.items.add( new File( [ bytes ], name ) );
		}
		document.body.dispatchEvent( new DragEvent( 'drop', { dataTransfer: transfer, bubbles: true, cancelable: true } ) );
	}, files );
	await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 5, null, { timeout: 60_000 } );
	assert.match( await page.locator( '#cad-info' ).innerText(), /tjoint\.stl: 52 triangles/ );
	assert.equal( await page.getByRole( 'button', { name: 'Scanner view', exact: true } ).isDisabled(), false );
} );

test( 'a bad scan with no verdict yet: the scan, the model and the points stay, and register still works', async () => {
	const page = app.page;
	const before = await page.evaluate( () => ( { scan: window.weldpath.model.scan.sha256, cad: window.weldpath.model.cad.sha256, clicks: window.weldpath.model.clicks } ) );
	assert.equal( await page.evaluate( () => window.weldpath.model.verdict ), null );
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( { name: 'cut-short.ply', mimeType: 'application/octet-stream', buffer: readFileSync( join( SAMPLE, 'scan.ply' ) ).subarray( 0, 5000 ) } );
	await page.getByRole( 'alert' ).filter( { hasText: /cut-short\.ply/ } ).waitFor( { timeout: 30_000 } );
	await page.waitForFunction( () => window.weldpath.model.busy === null );
	const after = await page.evaluate( () => ( { scan: window.weldpath.model.scan.sha256, cad: window.weldpath.model.cad.sha256, clicks: window.weldpath.model.clicks } ) );
	assert.deepEqual( after, before );
	assert.match( await page.locator( '#scan-info' ).innerText(), /scan\.ply: 74,985 points/ );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
} );
