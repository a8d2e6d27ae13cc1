// Issue 12: a .gltf with its buffer in a .bin beside it (the layout most exporters write) opens
// when both files are picked or dropped together, with a texture the geometry does not need;
// alone, the core's message names the missing file. The browser's XML equals the CLI's, which
// reads the .bin from the .gltf's folder. The pair is written here from the sample's GLB.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { openApp, waitForVerdict, download, runCli, assertClean, closePage, SAMPLE } from './helpers.mjs';

let app;
let dir;

/** The sample GLB as tjoint.gltf (buffer 0 in tjoint.bin, an image steel.png) + tjoint.bin. */
function splitGlb( glb ) {
	const json = glb.readUInt32LE( 12 );
	const binAt = 20 + json;
	assert.equal( glb.subarray( binAt + 4, binAt + 8 ).toString( 'latin1' ), 'BIN\0' );
	const doc = JSON.parse( glb.subarray( 20, 20 + json ).toString( 'utf8' ) );
	doc.buffers[ 0 ].uri = 'tjoint.bin';
	doc.images = [ { uri: 'steel.png' } ];
	return { gltf: JSON.stringify( doc ), bin: glb.subarray( binAt + 8, binAt + 8 + glb.readUInt32LE( binAt ) ) };
}

before( async () => {
	dir = mkdtempSync( join( tmpdir(), 'weldpath-gltf-' ) );
	const { gltf, bin } = splitGlb( readFileSync( join( SAMPLE, 'tjoint.glb' ) ) );
	writeFileSync( join( dir, 'tjoint.gltf' ), gltf );
	writeFileSync( join( dir, 'tjoint.bin' ), bin );
	writeFileSync( join( dir, 'steel.png' ), 'not read' );
	app = await openApp( { query: '?sample=0' } );
	await app.page.waitForSelector( 'html[data-started]', { timeout: 60_000 } );
} );

after( async () => {
	if ( app ) await app.close();
} );

afterEach( () => assertClean( app ) );

test( 'issue 12: a .gltf alone names its missing .bin; picked with it (and a texture), it opens', async () => {
	const page = app.page;
	const cadInput = page.getByLabel( 'CAD model', { exact: true } );
	await cadInput.setInputFiles( join( dir, 'tjoint.gltf' ) );
	const alert = page.getByRole( 'alert' );
	await alert.filter( { hasText: /tjoint\.bin/ } ).waitFor( { timeout: 30_000 } );
	assert.match( await alert.innerText(), /^buffer 0 is in the file 'tjoint\.bin' beside the \.gltf.*both files together.* — tjoint\.gltf$/ );
	await cadInput.setInputFiles( [ 'tjoint.gltf', 'tjoint.bin', 'steel.png' ].map( ( f ) => join( dir, f ) ) );
	await page.locator( '#cad-info' ).filter( { hasText: /tjoint\.gltf/ } ).waitFor( { timeout: 60_000 } );
	assert.match( await page.locator( '#cad-info' ).innerText(), /tjoint\.gltf: 52 triangles/ );
} );

test( 'issue 12: a .gltf and its .bin dropped with the scan and the job: the CLI\'s XML', async () => {
	const page = app.page;
	const names = [ [ dir, 'tjoint.gltf' ], [ dir, 'tjoint.bin' ], [ SAMPLE, 'scan.ply' ], [ SAMPLE, 'job.json' ] ];
	const files = names.map( ( [ d, name ] ) => ( { name, data: readFileSync( join( d, name ) ).toString( 'base64' ) } ) );
	await page.evaluate( ( list ) => {
		const transfer = new DataTransfer();
		for ( const { name, data } of list ) transfer.items.add( new File( [ Uint8Array.from( atob( data ), ( c ) => c.charCodeAt( 0 ) ) ], name ) );
		document.body.dispatchEvent( new DragEvent( 'drop', { dataTransfer: transfer, bubbles: true, cancelable: true } ) );
	}, files );
	await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 5, null, { timeout: 60_000 } );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const cli = runCli( { cad: join( dir, 'tjoint.gltf' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: join( SAMPLE, 'job.json' ) } );
	assert.equal( xml.text, cli.xml, 'XML: browser and CLI' );
	assert.match( xml.text, /cad="tjoint\.gltf"/ );
	// The job reopens with its .bin (kept beside the .gltf on this device) and its result.
	await page.evaluate( () => window.weldpath.autosave.idle() );
	await closePage( app, page );
	const next = await app.newPage();
	await next.waitForSelector( 'html[data-restored="yes"]', { timeout: 120_000 } );
	await next.waitForFunction( () => window.weldpath.model.verdict?.restored === true, null, { timeout: 60_000 } );
	assert.match( await next.locator( '#cad-info' ).innerText(), /tjoint\.gltf: 52 triangles/ );
	const again = await download( next, 'Export XML' );
	assert.ok( again.text === xml.text, 'the XML after the reload is byte-identical' );
} );

test( 'issue 12: a GLB whose JSON chunk is not padded opens, and the page says it was read leniently', async () => {
	const page = app.page;
	const glb = readFileSync( join( SAMPLE, 'tjoint.glb' ) );
	const json = glb.subarray( 20, 20 + glb.readUInt32LE( 12 ) ).toString( 'utf8' ).trimEnd() + ' '.repeat( 4 );
	// 1 to 3 bytes past a multiple of 4: the BIN chunk right after it.
	const text = json.length % 4 === 0 ? json.slice( 0, - 1 ) : json;
	const bin = glb.subarray( 20 + glb.readUInt32LE( 12 ) );
	const head = Buffer.alloc( 20 );
	head.write( 'glTF', 0, 'latin1' );
	head.writeUInt32LE( 2, 4 );
	head.writeUInt32LE( 20 + text.length + bin.length, 8 );
	head.writeUInt32LE( text.length, 12 );
	head.write( 'JSON', 16, 'latin1' );
	const unpadded = Buffer.concat( [ head, Buffer.from( text, 'utf8' ), bin ] );
	await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( { name: 'unpadded.glb', mimeType: 'model/gltf-binary', buffer: unpadded } );
	await page.locator( '#cad-info' ).filter( { hasText: /unpadded\.glb: 52 triangles/ } ).waitFor( { timeout: 60_000 } );
	const message = await page.locator( '#message' ).innerText();
	assert.match( message, /^Loaded unpadded\.glb, read leniently: warning: glTF file at byte 12: the chunk here is \d+ bytes, not padded to a multiple of 4\b.* — unpadded\.glb$/ );
} );
