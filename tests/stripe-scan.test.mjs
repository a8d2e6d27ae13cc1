// The structured-light scanner in the page: the sample job with its stripe image as the scan
// (the image reconstructed in the core with the scanner's calibration and pose), the image
// shown beside the 3D view with the detected stripes and their indices drawn over it (the
// paper's Fig. 3), GO and the CLI's bytes for `weldpath plan --scan stripes.png --calibration
// ... --scan-pose ...`; a stripe image opened without its calibration or pose is refused and
// the open job kept; a dropped image + calibration + pose opens; a reload restores it.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import {
	openApp, waitForSample, download, runCli, waitForVerdict, parseXml, assertClean, closePage,
	SAMPLE, OUTPUT,
} from './helpers.mjs';

let app;
const figures = {};
const IMAGE = join( SAMPLE, 'stripes.png' );
const CALIBRATION = join( SAMPLE, 'scanner-calibration.json' );
const POSE = join( SAMPLE, 'scanner-pose.json' );

before( async () => {
	app = await openApp();
	app.page.on( 'dialog', ( d ) => d.accept() );
} );

after( async () => {
	if ( app ) {
		if ( process.env.WELDPATH_E2E_LOGS ) console.log( app.logs.join( '\n' ) );
		await app.close();
	}
	console.log( `# figures: ${JSON.stringify( figures )}` );
	writeFileSync( join( OUTPUT, 'figures-stripes.json' ), JSON.stringify( figures, null, 2 ) );
} );

afterEach( () => assertClean( app ) );

const scanInfo = () => app.page.locator( '#scan-info' ).innerText();
const message = () => app.page.locator( '#message' ).innerText();

test( 'Open sample stripe image: the scan is reconstructed from the stripe image', async () => {
	const page = app.page;
	await waitForSample( page );
	const t0 = Date.now();
	await page.getByRole( 'button', { name: 'Open sample stripe image', exact: true } ).click();
	await page.waitForSelector( 'html[data-sample="stripes"]', { timeout: 120_000 } );
	figures.openStripeSampleMs = Date.now() - t0;
	const info = await scanInfo();
	assert.match( info, /^stripes\.png: [\d,]+ points$/ );
	figures.stripePoints = Number( info.replace( /\D/g, '' ) );
	assert.ok( figures.stripePoints > 20_000, info );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
	assert.equal( await page.locator( 'canvas' ).count(), 1, 'one canvas' );
} );

test( 'Show stripe image: the image with the detected stripes and their indices', async () => {
	const page = app.page;
	const toggle = page.getByRole( 'button', { name: 'Show stripe image', exact: true } );
	assert.equal( await toggle.isEnabled(), true );
	const panel = page.getByRole( 'figure', { name: 'Stripe image' } );
	assert.equal( await panel.isVisible(), false );
	await toggle.click();
	assert.equal( await toggle.getAttribute( 'aria-pressed' ), 'true' );
	await panel.waitFor( { state: 'visible' } );
	const img = page.getByRole( 'img', { name: 'Stripe image stripes.png with the detected stripes drawn over it' } );
	await page.waitForFunction( () => document.getElementById( 'stripe-image' ).naturalWidth > 0 );
	const size = await img.evaluate( ( el ) => [ el.naturalWidth, el.naturalHeight ] );
	assert.deepEqual( size, [ 1280, 1024 ] );
	const drawn = await page.evaluate( () => {
		const svg = document.getElementById( 'stripe-overlay' );
		const lines = [ ...svg.querySelectorAll( 'polyline' ) ];
		return {
			viewBox: svg.getAttribute( 'viewBox' ),
			lines: lines.length,
			reference: lines.filter( ( l ) => l.classList.contains( 'reference' ) ).length,
			unindexed: lines.filter( ( l ) => l.classList.contains( 'unindexed' ) ).length,
			indices: [ ...new Set( lines.map( ( l ) => l.dataset.stripe ).filter( Boolean ).map( Number ) ) ].sort( ( a, b ) => a - b ),
			labels: [ ...svg.querySelectorAll( 'text' ) ].map( ( t ) => t.textContent ),
		};
	} );
	figures.stripeOverlay = { lines: drawn.lines, reference: drawn.reference, unindexed: drawn.unindexed, indices: drawn.indices.length, labels: drawn.labels.length };
	assert.equal( drawn.viewBox, '0 0 1280 1024' );
	assert.ok( drawn.lines > 50, `${drawn.lines} stripe segments drawn` );
	assert.ok( drawn.reference >= 1, 'the reference stripe is drawn' );
	assert.ok( drawn.labels.includes( '45' ), 'the reference index 45 is written on it' );
	assert.ok( drawn.indices.length > 40, `${drawn.indices.length} stripe indices` );
	// Consecutive indices around the reference: the stripes are numbered, not guessed apart.
	for ( let n = 40; n <= 50; n ++ ) assert.ok( drawn.indices.includes( n ), `stripe ${n} indexed` );
	const caption = await page.locator( '#stripe-caption' ).innerText();
	assert.match( caption, /^stripes\.png: [\d,]+ stripe centres in [\d,]+ segments; [\d,]+ indexed from the reference stripe 45, [\d,]+ points/ );
	assert.equal( await page.locator( 'canvas' ).count(), 1, 'still one canvas' );
	await page.waitForTimeout( 300 );
	await page.screenshot( { path: join( OUTPUT, 'stripe-image.png' ) } );
} );

test( 'register on the stripe scan: GO, and the CLI\'s bytes', async () => {
	const page = app.page;
	await page.getByRole( 'button', { name: 'Compute visibility', exact: true } ).click();
	await page.locator( '#visibility-info' ).filter( { hasText: /visible samples/ } ).waitFor( { timeout: 60_000 } );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /\bGO\b/ );
	assert.doesNotMatch( text, /NO-GO/ );
	const xml = await download( page, 'Export XML' );
	const rapid = await download( page, 'Export RAPID' );
	const cli = runCli( {
		cad: join( SAMPLE, 'tjoint.stl' ), scans: [ IMAGE ], job: join( SAMPLE, 'job.json' ),
		extra: [ '--calibration', CALIBRATION, '--scan-pose', POSE ],
	} );
	writeFileSync( join( OUTPUT, 'stripes-browser.xml' ), xml.text );
	writeFileSync( join( OUTPUT, 'stripes-cli.xml' ), cli.xml );
	const parsed = parseXml( xml.text );
	assert.equal( parsed.registration.verdict, 'go' );
	assert.match( xml.text, /scan="stripes\.png"/ );
	assert.equal( xml.text, cli.xml, 'the browser\'s XML is the CLI\'s' );
	assert.equal( rapid.text, cli.rapid, 'the browser\'s RAPID is the CLI\'s' );
} );

test( 'a stripe image without its calibration or pose is refused; the open job stays', async () => {
	const page = app.page;
	const before = await scanInfo();
	const input = page.getByLabel( 'Scan', { exact: true } );
	await input.setInputFiles( [ IMAGE ] );
	// Each wait is for its own message: the first one also speaks of a calibration and a pose.
	await page.waitForFunction( () => /is a stripe image/.test( document.getElementById( 'message' ).textContent ) );
	assert.match( await message(), /stripes\.png is a stripe image .*calibration/ );
	assert.equal( await scanInfo(), before );
	await input.setInputFiles( [ IMAGE, CALIBRATION ] );
	await page.waitForFunction( () => /came with \d+ scanner pose file/.test( document.getElementById( 'message' ).textContent ) );
	assert.match( await message(), /1 stripe image \(stripes\.png\) came with 0 scanner pose files/ );
	assert.equal( await scanInfo(), before );
	assert.match( await page.getByRole( 'status' ).innerText(), /^GO\b/, 'the verdict is kept' );
	// A bad calibration: the core's error names the file.
	const file = ( path, name ) => ( { name, mimeType: name.endsWith( '.png' ) ? 'image/png' : 'application/json', buffer: readFileSync( path ) } );
	await input.setInputFiles( [
		file( IMAGE, 'stripes.png' ), file( POSE, 'scanner-pose.json' ),
		{ name: 'bad-calibration.json', mimeType: 'application/json', buffer: Buffer.from( '{"weldpath_scanner": 1, "ds_mm": -3}' ) },
	] );
	await page.waitForFunction( () => /bad-calibration\.json/.test( document.getElementById( 'message' ).textContent ) );
	assert.equal( await scanInfo(), before );
	assert.match( await page.getByRole( 'status' ).innerText(), /^GO\b/, 'the verdict is kept' );
} );

test( 'dropped image + calibration + pose open as the scan', async () => {
	const page = app.page;
	await page.getByRole( 'button', { name: 'Open sample', exact: true } ).click();
	await page.waitForSelector( 'html[data-sample="shown"]' );
	await page.waitForFunction( () => /scan\.ply/.test( document.getElementById( 'scan-info' ).textContent ) );
	assert.equal( await page.getByRole( 'button', { name: 'Show stripe image', exact: true } ).isEnabled(), false );
	// Replacing a scan that has a verdict is asked first (issue 13): yes.
	page.once( 'dialog', ( d ) => d.accept() );
	await page.evaluate( async () => {
		const transfer = new DataTransfer();
		for ( const name of [ 'scanner-pose.json', 'stripes.png', 'scanner-calibration.json' ] ) {
			const blob = await ( await fetch( `./sample/${name}` ) ).blob();
			transfer.items.add( new File( [ blob ], name, { type: blob.type } ) );
		}
		document.dispatchEvent( new DragEvent( 'drop', { dataTransfer: transfer, bubbles: true, cancelable: true } ) );
	} );
	await page.waitForFunction( () => /^stripes\.png:/.test( document.getElementById( 'scan-info' ).textContent ) );
	assert.equal( Number( ( await scanInfo() ).replace( /\D/g, '' ) ), figures.stripePoints, 'the same patch as the sample\'s' );
	assert.equal( await page.locator( '#points li' ).count(), 5, 'the points are kept' );
	assert.equal( await page.getByRole( 'button', { name: 'Show stripe image', exact: true } ).isEnabled(), true );
} );

test( 'a reload restores the stripe scan with its calibration and pose', async () => {
	// Let the autosave write, then close the tab and open the page again.
	await app.page.waitForFunction( () => /saved on this device/.test( document.getElementById( 'storage-info' ).textContent ) );
	await app.page.waitForTimeout( 500 );
	await closePage( app );
	const page = await app.newPage();
	page.on( 'dialog', ( d ) => d.accept() );
	await page.waitForSelector( 'html[data-restored="yes"]', { timeout: 120_000 } );
	assert.match( await page.locator( '#scan-info' ).innerText(), /^stripes\.png: [\d,]+ points$/ );
	assert.equal( Number( ( await page.locator( '#scan-info' ).innerText() ).replace( /\D/g, '' ) ), figures.stripePoints );
	await page.getByRole( 'button', { name: 'Show stripe image', exact: true } ).click();
	await page.getByRole( 'figure', { name: 'Stripe image' } ).waitFor( { state: 'visible' } );
	assert.ok( await page.locator( '#stripe-overlay polyline' ).count() > 50 );
} );
