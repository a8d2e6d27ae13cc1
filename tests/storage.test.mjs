// When the device will not keep the job, the user is told and the page goes on working: a
// browser that refuses storage (private window, blocked site data), and a device too full for
// the scan (the origin's quota set low through the DevTools protocol). After a reload the part
// that fitted comes back, the page asks for the file that did not, and once it is opened again
// the points and placement return.

import { test, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, assertClean, closePage, SAMPLE, OUTPUT } from './helpers.mjs';

const apps = [];
let current = null;

after( async () => {
	for ( const app of apps ) await app.close();
} );

afterEach( () => assertClean( current ) );

test( 'storage refused: the user is told, the sample opens and registers', async () => {
	current = await openApp( {
		beforeGoto: ( { context } ) => context.addInitScript( () => {
			// What a locked-down browser does: every open of a database fails.
			IDBFactory.prototype.open = function () {
				throw new DOMException( 'The user denied permission to access the database.', 'SecurityError' );
			};
		} ),
	} );
	apps.push( current );
	const page = current.page;
	await waitForSample( page );
	// Said as an error once the page is up (not hidden behind the sample's message), and kept
	// in view beside the files.
	assert.match( await page.getByRole( 'alert' ).innerText(), /does not let the page keep your job.*Save job/ );
	assert.match( await page.locator( '#storage-info' ).innerText(), /Not saved on this device/ );
	await page.screenshot( { path: join( OUTPUT, 'storage-refused.png' ) } );
	assert.equal( await page.evaluate( () => window.weldpath.model.storage.status ), 'refused' );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	assert.ok( current.logs.every( ( l ) => ! /pageerror/.test( l ) ), current.logs.join( '\n' ) );
} );

test( 'no room for the scan: told at once; after a reload the page asks for it, then the job is back', async () => {
	current = await openApp( {
		query: '?sample=0',
		beforeGoto: async ( { context, page, origin } ) => {
			const cdp = await context.newCDPSession( page );
			// Room for the CAD model, the job file and the state record, not the 0.9 MB scan.
			await cdp.send( 'Storage.overrideQuotaForOrigin', { origin, quotaSize: 200_000 } );
		},
	} );
	apps.push( current );
	let page = current.page;
	await page.waitForSelector( 'html[data-started]', { timeout: 60_000 } );
	await page.evaluate( () => {
		window.__said = [];
		window.weldpath.model.signals.message.add( ( text, kind ) => window.__said.push( `${kind}: ${text}` ) );
	} );
	await page.getByRole( 'button', { name: 'Open sample', exact: true } ).click();
	await waitForSample( page );
	await page.getByLabel( 'Placement y (mm)', { exact: true } ).fill( '-1' );
	await page.getByRole( 'button', { name: 'Apply placement', exact: true } ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 13 ] === - 1 );
	await page.locator( '#storage-info' ).filter( { hasText: /except scan\.ply \(no room\)/ } ).waitFor( { timeout: 30_000 } );
	const said = await page.evaluate( () => window.__said );
	assert.ok( said.some( ( s ) => /^error: This device is out of room for scan\.ply/.test( s ) ), said.join( '\n' ) );
	await page.evaluate( () => window.weldpath.autosave.idle() );
	const before = await page.evaluate( () => ( { clicks: window.weldpath.model.clicks, pose: window.weldpath.model.pose, cad: window.weldpath.model.cad.sha256 } ) );
	await page.screenshot( { path: join( OUTPUT, 'storage-full.png' ) } );

	await closePage( current );
	page = await current.newPage( '' );
	await page.waitForSelector( 'html[data-restored="partly"]', { timeout: 60_000 } );
	const alert = await page.getByRole( 'alert' ).innerText();
	assert.match( alert, /could not keep scan\.ply: open it again/ );
	assert.match( await page.locator( '#cad-info' ).innerText(), /tjoint\.stl/, 'the CAD model was kept' );
	assert.match( await page.locator( '#scan-info' ).innerText(), /no scan/ );
	// A change meanwhile, and another reload: the job still waits for its scan.
	await page.getByRole( 'button', { name: 'Fit view', exact: true } ).click();
	await page.evaluate( () => window.weldpath.autosave.idle() );
	await closePage( current );
	page = await current.newPage( '' );
	await page.waitForSelector( 'html[data-restored="partly"]', { timeout: 60_000 } );
	assert.match( await page.getByRole( 'alert' ).innerText(), /could not keep scan\.ply/ );
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( join( SAMPLE, 'scan.ply' ) );
	await page.waitForSelector( 'html[data-restored="yes"]', { timeout: 60_000 } );
	const after = await page.evaluate( () => ( { clicks: window.weldpath.model.clicks, pose: window.weldpath.model.pose, cad: window.weldpath.model.cad.sha256 } ) );
	assert.deepEqual( after, before, 'points and placement are back' );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
} );
