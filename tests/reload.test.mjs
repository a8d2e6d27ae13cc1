// Issue 12, part 3: a job reopens with its result, and two tabs on one job lose nothing.
// (a) GO on the sample job, both exports downloaded, the tab reloaded: the verdict is back and
//     both exports are enabled without registering again, and give the same bytes;
// (b) after the reload an edit (a point deleted) clears the verdict, the panel says why, the
//     exports are disabled, and undo does not bring it back;
// (c) a second tab on the job is told it is read-only and refuses edits; the first tab's edit
//     made meanwhile and the second tab's edit after it took over are both kept.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, download, assertClean, closePage, OUTPUT } from './helpers.mjs';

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

const button = ( page, name ) => page.getByRole( 'button', { name, exact: true } );
const verdict = ( page ) => page.locator( '#verdict' ).innerText();

async function waitForRestored( page ) {
	await page.waitForSelector( 'html[data-restored="yes"]', { timeout: 120_000 } );
	await page.waitForFunction( () => window.weldpath.model.tagged?.points.length === window.weldpath.model.clicks.length, null, { timeout: 30_000 } );
}

/** Reloads the tab as a person does: closed (pagehide saves), opened again. */
async function reopen( page ) {
	await page.evaluate( () => window.weldpath.autosave.idle() );
	await closePage( app, page );
	const next = await app.newPage();
	await waitForRestored( next );
	return next;
}

let exported;

test( 'issue 12: after GO and a reload the verdict is back and the exports are the same bytes, without registering', async () => {
	let page = app.page;
	await button( page, 'Register' ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const rapid = await download( page, 'Export RAPID' );
	assert.match( xml.text, /^<\?xml/ );
	assert.match( rapid.text, /MODULE/ );
	exported = { xml: xml.text, rapid: rapid.text };
	const before = await page.evaluate( () => ( { key: window.weldpath.model.result.key, pose: window.weldpath.model.verdict.robotFromCad } ) );
	assert.match( before.key, /^[0-9a-f]{64}$/ );

	page = await reopen( page );
	await page.waitForFunction( () => window.weldpath.model.verdict?.restored === true, null, { timeout: 30_000 } );
	const text = await verdict( page );
	assert.match( text, /^GO\b/ );
	assert.match( text, /Restored from this device with the job/ );
	assert.match( text, /Global RMSE\s+0\.\d{3} mm/ );
	const after = await page.evaluate( () => ( {
		key: window.weldpath.model.result.key, pose: window.weldpath.model.verdict.robotFromCad,
		registered: window.weldpath.timings.register ?? null, visibility: window.weldpath.model.visibility,
	} ) );
	assert.equal( after.key, before.key, 'the same inputs' );
	assert.deepEqual( after.pose, before.pose, 'the registered pose, exactly' );
	assert.equal( after.registered, null, 'no registration ran after the reload' );
	assert.equal( after.visibility, null, 'nor a visibility' );
	assert.equal( await button( page, 'Export XML' ).isEnabled(), true );
	assert.equal( await button( page, 'Export RAPID' ).isEnabled(), true );
	await page.locator( '#verdict' ).scrollIntoViewIfNeeded();
	await page.screenshot( { path: join( OUTPUT, 'reload-verdict.png' ) } );
	const xml2 = await download( page, 'Export XML' );
	const rapid2 = await download( page, 'Export RAPID' );
	assert.equal( xml2.name, xml.name );
	assert.ok( xml2.text === exported.xml, 'the XML after the reload is byte-identical' );
	assert.ok( rapid2.text === exported.rapid, 'the RAPID module after the reload is byte-identical' );
	console.log( `# reload: XML ${Buffer.byteLength( xml2.text )} bytes and RAPID ${Buffer.byteLength( rapid2.text )} bytes identical, key ${after.key.slice( 0, 12 )}` );
} );

test( 'issue 12: after the reload an edit clears the verdict visibly and disables the exports', async () => {
	let page = app.pages.at( - 1 );
	assert.match( await verdict( page ), /^GO\b/ );
	await page.locator( '#points li' ).nth( 1 ).getByRole( 'button' ).click();
	await button( page, 'Delete point' ).click();
	await page.waitForFunction( () => window.weldpath.model.clicks.length === 4 );
	const text = await verdict( page );
	assert.match( text, /The verdict was cleared because the points changed\. Register again/ );
	assert.doesNotMatch( text, /\bGO\b/ );
	assert.equal( await button( page, 'Export XML' ).isDisabled(), true );
	assert.equal( await button( page, 'Export RAPID' ).isDisabled(), true );
	// Undo back to the very inputs does not bring the verdict back (a cleared result stays
	// cleared until the next Register).
	await button( page, 'Undo' ).click();
	await page.waitForFunction( () => window.weldpath.model.clicks.length === 5 );
	assert.match( await verdict( page ), /cleared because the points changed/ );
	assert.equal( await button( page, 'Export XML' ).isDisabled(), true );
	// Nor does a reload: the saved job has no result any more.
	page = await reopen( page );
	assert.equal( await page.evaluate( () => window.weldpath.model.verdict ), null );
	assert.equal( await button( page, 'Export XML' ).isDisabled(), true );
	// A placement changed by undo says so.
	await button( page, 'Register' ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	await page.getByLabel( 'Placement x (mm)', { exact: true } ).fill( '1' );
	await button( page, 'Apply placement' ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 12 ] === 1 );
	await button( page, 'Undo' ).click();
	await page.waitForFunction( () => window.weldpath.model.pose[ 12 ] === 0 );
	assert.match( await verdict( page ), /cleared because the part's placement changed\. Register/ );
} );

test( 'issue 12: a second tab on the job is read-only until it takes over, and no edit of either is lost', async () => {
	const first = app.pages.at( - 1 );
	const clicks = ( page ) => page.evaluate( () => window.weldpath.model.clicks.length );
	assert.equal( await clicks( first ), 5 );
	await first.evaluate( () => window.weldpath.autosave.idle() );
	const second = await app.newPage();
	await second.waitForSelector( 'html[data-started][data-tab="reader"]', { timeout: 120_000 } );
	// The second tab is told, in a status message, and the first tab too.
	const banner = second.locator( '#tab-banner' );
	assert.equal( await banner.getAttribute( 'role' ), 'status' );
	assert.match( await banner.innerText(), /open in another tab, which is editing it: this tab is read-only/ );
	await first.getByRole( 'alert' ).filter( { hasText: /opened in another tab too/ } ).waitFor( { timeout: 10_000 } );
	assert.equal( await first.locator( '#tab-banner' ).isHidden(), true );
	await second.screenshot( { path: join( OUTPUT, 'second-tab.png' ) } );
	// Its edits are refused: the tools are inert and the keys say why.
	assert.equal( await second.evaluate( () => document.querySelector( 'main' ).inert && document.querySelector( 'header' ).inert ), true );
	await second.evaluate( () => window.weldpath.model.history.execute( { execute() { throw new Error( 'ran' ); }, toJSON() {} } ) );
	assert.match( await second.getByRole( 'alert' ).innerText(), /read-only/ );

	// The first tab edits on: a point deleted.
	await first.locator( '#points li' ).nth( 0 ).getByRole( 'button' ).click();
	await button( first, 'Delete point' ).click();
	await first.waitForFunction( () => window.weldpath.model.clicks.length === 4 );
	const edited = await first.evaluate( () => window.weldpath.model.clicks );

	// The second takes over at once (the first's save is still inside its debounce): it gets
	// the first tab's edit, and the first turns read-only.
	await second.getByRole( 'button', { name: 'Take over here', exact: true } ).click();
	await second.waitForSelector( 'html[data-tab="editor"][data-restored="yes"]', { timeout: 120_000 } );
	await second.waitForFunction( () => window.weldpath.model.tagged?.points.length === window.weldpath.model.clicks.length, null, { timeout: 30_000 } );
	assert.deepEqual( await second.evaluate( () => window.weldpath.model.clicks ), edited, 'the first tab\'s edit is kept' );
	await first.waitForSelector( 'html[data-tab="reader"]' );
	assert.match( await first.locator( '#tab-banner' ).innerText(), /Another tab took over this job: this tab is now read-only/ );
	const firstSaves = await first.evaluate( () => window.weldpath.autosave.saves );

	// The second tab edits: another point deleted. The first saves nothing more.
	await second.locator( '#points li' ).nth( 0 ).getByRole( 'button' ).click();
	await button( second, 'Delete point' ).click();
	await second.waitForFunction( () => window.weldpath.model.clicks.length === 3 );
	const edited2 = await second.evaluate( () => window.weldpath.model.clicks );
	await second.evaluate( () => window.weldpath.autosave.idle() );
	assert.equal( await first.evaluate( () => window.weldpath.autosave.saves ), firstSaves );

	// Both tabs closed, the job opened again: the second tab's edit is there.
	await closePage( app, first );
	await closePage( app, second );
	const third = await app.newPage();
	await waitForRestored( third );
	assert.equal( await third.evaluate( () => document.documentElement.dataset.tab ), 'editor' );
	assert.deepEqual( await third.evaluate( () => window.weldpath.model.clicks ), edited2, 'the second tab\'s edit is kept' );
} );
