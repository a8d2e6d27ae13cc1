// Determinism on a generated case: `weldpath sample --seed 3` writes another misplacement and
// another scan; the browser opens its glTF model, its meshed scan and its job through the file
// inputs, registers, and exports the same XML and RAPID bytes as `weldpath plan` natively.
// (The sample job itself is compared in sample-journey, tap-journey and no-lost-work.)

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { openApp, waitForVerdict, download, runCli, assertClean, CLI, OUTPUT } from './helpers.mjs';

let app;
let dir;

before( async () => {
	dir = mkdtempSync( join( tmpdir(), 'weldpath-seed3-' ) );
	execFileSync( CLI, [ 'sample', '--seed', '3', '--out', dir ] );
	app = await openApp( { query: '?sample=0' } );
	await app.page.waitForSelector( 'html[data-started]', { timeout: 60_000 } );
} );

after( async () => {
	if ( app ) await app.close();
} );

afterEach( () => assertClean( app ) );

test( 'seed 3, glTF model and meshed scan: the browser writes the CLI\'s XML and RAPID', async () => {
	const page = app.page;
	await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( join( dir, 'tjoint.glb' ) );
	await page.locator( '#cad-info' ).filter( { hasText: /tjoint\.glb/ } ).waitFor( { timeout: 60_000 } );
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( join( dir, 'scan-meshed.ply' ) );
	await page.locator( '#scan-info' ).filter( { hasText: /scan-meshed\.ply/ } ).waitFor( { timeout: 60_000 } );
	await page.getByLabel( 'Job', { exact: true } ).setInputFiles( join( dir, 'job.json' ) );
	await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 5, null, { timeout: 30_000 } );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const rapid = await download( page, 'Export RAPID' );
	assert.equal( xml.name, 'tjoint.xml' );
	const cli = runCli( { cad: join( dir, 'tjoint.glb' ), scans: [ join( dir, 'scan-meshed.ply' ) ], job: join( dir, 'job.json' ) } );
	writeFileSync( join( OUTPUT, 'seed3-browser.xml' ), xml.text );
	writeFileSync( join( OUTPUT, 'seed3-cli.xml' ), cli.xml );
	assert.equal( xml.text, cli.xml, 'XML: browser and CLI' );
	assert.equal( rapid.text, cli.rapid, 'RAPID: browser and CLI' );
	assert.match( xml.text, /cad="tjoint\.glb"/ );
} );
