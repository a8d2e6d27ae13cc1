// Offline: after the first visit the service worker holds the app shell, so the app opens and
// works with the network off: the saved job comes back, registers to GO and exports the CLI's
// bytes, and the sample opens from the cache too. The network is off twice over: the browser's
// offline mode, and the test server drops every connection unanswered (Chromium's offline mode
// does not cover the browser's own check for a new sw.js, the one request that still reaches
// the server; it fails as it would on a cut network and the app does not need it).

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, download, runCli, assertClean, SAMPLE, DIST, OUTPUT } from './helpers.mjs';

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

/** The files the service worker caches on install (its SHELL and SAMPLE lists). */
function precacheList() {
	const sw = readFileSync( join( DIST, 'sw.js' ), 'utf8' );
	const list = ( name ) => [ ...new RegExp( `const ${name} = \\[([^\\]]*)\\]` ).exec( sw )[ 1 ].matchAll( /'([^']+)'/g ) ].map( ( m ) => m[ 1 ] );
	return [ ...list( 'SHELL' ), ...list( 'SAMPLE' ) ];
}

test( 'the first visit installs the service worker with the whole app shell cached', async () => {
	const page = app.page;
	const cached = await page.evaluate( async () => {
		// `ready` resolves once there is an active worker, which may still be activating (its
		// activate handler clearing old caches): wait for it to finish.
		const registration = await navigator.serviceWorker.ready;
		const active = registration.active;
		if ( active.state !== 'activated' ) {
			await new Promise( ( resolve ) => active.addEventListener( 'statechange', () => active.state === 'activated' && resolve() ) );
		}
		const names = await caches.keys();
		const urls = [];
		for ( const name of names ) for ( const r of await ( await caches.open( name ) ).keys() ) urls.push( new URL( r.url ).pathname );
		return { state: registration.active.state, names, urls };
	} );
	assert.equal( cached.state, 'activated' );
	assert.deepEqual( cached.names.filter( ( n ) => n.startsWith( 'weldpath-shell-v' ) ).length, 1, cached.names.join( ', ' ) );
	const want = precacheList().map( ( u ) => new URL( u, app.url ).pathname );
	for ( const path of want ) assert.ok( cached.urls.includes( path ), `${path} is cached` );
	// Every file the app asked for so far is one the install caches.
	const asked = [ ...new Set( app.requests.filter( ( u ) => u.startsWith( app.origin + '/' ) ).map( ( u ) => new URL( u ).pathname ) ) ];
	for ( const path of asked ) assert.ok( want.includes( path ) || path === '/sw.js', `${path} is in sw.js's lists` );
	assert.ok( await page.evaluate( () => window.weldpath.autosave.idle().then( () => window.weldpath.autosave.saves ) ) > 0 );
} );

test( 'with the network off, a reload opens the app and the saved job; register: GO, the CLI\'s bytes', async () => {
	const page = app.page;
	await app.context.setOffline( true );
	app.server.unplugged = true;
	const hits = app.server.hits.length;
	assert.equal( await page.evaluate( () => navigator.onLine ), false );
	await page.reload();
	await page.waitForSelector( 'html[data-restored="yes"]', { timeout: 120_000 } );
	assert.ok( await page.evaluate( () => navigator.serviceWorker.controller !== null ), 'the page is served by the service worker' );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
	assert.match( await page.locator( '#cad-info' ).innerText(), /tjoint\.stl/ );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	const text = await waitForVerdict( page );
	assert.match( text, /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const rapid = await download( page, 'Export RAPID' );
	await page.screenshot( { path: join( OUTPUT, 'offline-go.png' ) } );
	assert.deepEqual( app.server.hits.slice( hits ).filter( ( u ) => u !== '/sw.js' ), [], 'nothing but the update check reached the server' );
	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: join( SAMPLE, 'job.json' ) } );
	assert.equal( xml.text, cli.xml );
	assert.equal( rapid.text, cli.rapid );
} );

test( 'with the network off, the sample itself opens from the cache', async () => {
	const page = app.page;
	const hits = app.server.hits.length;
	await page.goto( `${app.url}?restore=0` );
	await waitForSample( page );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
	assert.deepEqual( app.server.hits.slice( hits ).filter( ( u ) => u !== '/sw.js' ), [], 'nothing but the update check reached the server' );
	await app.context.setOffline( false );
	app.server.unplugged = false;
} );
