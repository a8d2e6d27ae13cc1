// Private and locked down: the page's Content-Security-Policy allows its own origin only (plus
// 'wasm-unsafe-eval' for the core and the import map's hash), the server sends the same policy,
// the browser enforces it (eval, inline scripts, other origins are refused, in the page and in
// the worker), no code the app loads uses eval, and a hostile CAD file name gives safe download
// names and RAPID identifiers.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { createHash } from 'node:crypto';
import { cpSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, assertClean, cspViolations, SAMPLE, DIST, OUTPUT } from './helpers.mjs';
import { safeStem } from '../web/names.js';

let app;
let hostileXml = null;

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

const html = () => readFileSync( join( DIST, 'index.html' ), 'utf8' );

function metaCsp() {
	return /<meta http-equiv="Content-Security-Policy" content="([^"]+)">/.exec( html() )[ 1 ];
}

function directives( policy ) {
	return Object.fromEntries( policy.split( ';' ).map( ( d ) => d.trim().split( /\s+/ ) ).filter( ( d ) => d[ 0 ] ).map( ( [ k, ...v ] ) => [ k, v ] ) );
}

test( 'the policy: this origin only, the import map by its hash; the server sends the same', async () => {
	const d = directives( metaCsp() );
	assert.deepEqual( d[ 'default-src' ], [ "'self'" ] );
	const importmap = /<script type="importmap">([\s\S]*?)<\/script>/.exec( html() )[ 1 ];
	const hash = `'sha256-${createHash( 'sha256' ).update( importmap ).digest( 'base64' )}'`;
	assert.deepEqual( d[ 'script-src' ], [ "'self'", "'wasm-unsafe-eval'", hash ], 'script-src allows the import map by its hash, nothing inline else' );
	for ( const [ k, v ] of Object.entries( { 'worker-src': [ "'self'" ], 'style-src': [ "'self'" ], 'connect-src': [ "'self'" ], 'img-src': [ "'self'", 'data:', 'blob:' ], 'object-src': [ "'none'" ], 'base-uri': [ "'none'" ], 'form-action': [ "'none'" ] } ) ) {
		assert.deepEqual( d[ k ], v, k );
	}
	assert.equal( /<script(?![^>]*\bsrc=)(?![^>]*type="importmap")[^>]*>/.test( html() ), false, 'no inline script but the import map' );
	assert.equal( / style="/.test( html() ), false, 'no inline style' );
	const response = await fetch( app.url );
	assert.equal( response.headers.get( 'content-security-policy' ), `${metaCsp()}; frame-ancestors 'none'` );
	const worker = await fetch( new URL( 'web/worker.js', app.url ) );
	assert.equal( worker.headers.get( 'content-security-policy' ), `${metaCsp()}; frame-ancestors 'none'`, 'the worker runs under it too' );
} );

test( 'no code the app loads calls eval or new Function', () => {
	const sw = readFileSync( join( DIST, 'sw.js' ), 'utf8' );
	const files = [ ...sw.matchAll( /'\.\/([^']+\.js)'/g ) ].map( ( m ) => m[ 1 ] );
	assert.ok( files.length > 10, files.join( ' ' ) );
	for ( const file of [ ...files, 'sw.js' ] ) {
		const text = readFileSync( join( DIST, file ), 'utf8' );
		assert.doesNotMatch( text, /\beval\s*\(|new\s+Function\s*\(|\bFunction\s*\(\s*['"`]|setTimeout\s*\(\s*['"`]/, file );
	}
} );

// Served beside a copy of the app: a script of the page's own origin (so CSP lets it run) that
// tries what the policy forbids, in the page and in a worker, and reports what happened.
const PROBE = `
const out = {};
try { out.eval = String( eval( '1 + 1' ) ); } catch ( e ) { out.eval = e.name; }
try { out.newFunction = String( new Function( 'return 2' )() ); } catch ( e ) { out.newFunction = e.name; }
const script = document.createElement( 'script' );
script.textContent = 'window.__inline = true;';
document.head.append( script );
setTimeout( () => {
	out.inline = window.__inline === true;
	fetch( 'http://127.0.0.2:9/' ).then( () => 'fetched', ( e ) => e.name ).then( ( f ) => {
		out.fetch = f;
		const worker = new Worker( './csp-probe-worker.js' );
		worker.onmessage = ( e ) => {
			out.worker = e.data;
			window.__probe = out;
		};
	} );
}, 0 );
`;
const PROBE_WORKER = `
const seen = [];
self.addEventListener( 'securitypolicyviolation', ( e ) => seen.push( e.effectiveDirective ) );
const out = {};
try { out.eval = String( eval( '1 + 1' ) ); } catch ( e ) { out.eval = e.name; }
fetch( 'http://127.0.0.2:9/' ).then( () => 'fetched', ( e ) => e.name ).then( ( f ) => {
	out.fetch = f;
	setTimeout( () => postMessage( { ...out, violations: seen } ), 50 );
} );
`;

test( 'the browser enforces it: eval, inline scripts and other origins are refused, in the page and a worker', async () => {
	const dir = mkdtempSync( join( tmpdir(), 'weldpath-csp-' ) );
	cpSync( DIST, dir, { recursive: true } );
	writeFileSync( join( dir, 'csp-probe.js' ), PROBE );
	writeFileSync( join( dir, 'csp-probe-worker.js' ), PROBE_WORKER );
	// An app of its own: the violations it provokes are expected ones.
	const probe = await openApp( { dir, query: '?sample=0&restore=0' } );
	try {
		const page = probe.page;
		await page.waitForSelector( 'html[data-started]', { timeout: 60_000 } );
		await page.evaluate( () => {
			const s = document.createElement( 'script' );
			s.src = './csp-probe.js';
			document.head.append( s );
		} );
		const result = await ( await page.waitForFunction( () => window.__probe, null, { timeout: 30_000 } ) ).jsonValue();
		assert.deepEqual( result, {
			eval: 'EvalError', newFunction: 'EvalError', inline: false, fetch: 'TypeError',
			worker: { eval: 'EvalError', fetch: 'TypeError', violations: [ 'script-src', 'connect-src' ] },
		} );
		const seen = await cspViolations( probe );
		assert.ok( seen.some( ( v ) => /^script-src blocked eval/.test( v ) ), seen.join( '\n' ) );
		assert.ok( seen.some( ( v ) => /^script-src-elem blocked inline/.test( v ) ), seen.join( '\n' ) );
		assert.ok( seen.some( ( v ) => /^connect-src blocked http:\/\/127\.0\.0\.2:9/.test( v ) ), seen.join( '\n' ) );
		assert.deepEqual( probe.requests.filter( ( u ) => u.includes( '127.0.0.2' ) ), [], 'the refused requests never left' );
	} finally {
		await probe.close();
		rmSync( dir, { recursive: true, force: true } );
	}
} );

test( 'a hostile CAD file name: safe download names, a valid RAPID module name, escaped XML', async () => {
	const page = app.page;
	const hostile = '..\\..\\CON <b>:"x"|?*\u202egpj\u0007.exe.stl';
	const stem = safeStem( hostile );
	assert.equal( stem, 'CON _b___x____gpj.exe' );
	// The sample's CAD bytes under that name: the same model, so the points stay.
	await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( { name: hostile, mimeType: 'model/stl', buffer: readFileSync( join( SAMPLE, 'tjoint.stl' ) ) } );
	await page.waitForFunction( () => /gpj/.test( window.weldpath.model.cad?.name ?? '' ), null, { timeout: 30_000 } );
	assert.equal( await page.locator( '#points li' ).count(), 5 );
	await page.getByRole( 'button', { name: 'Register', exact: true } ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	// What the page names each download (before the browser's own clean-up of the name).
	await page.evaluate( () => {
		window.__downloads = [];
		const click = HTMLAnchorElement.prototype.click;
		HTMLAnchorElement.prototype.click = function () {
			window.__downloads.push( this.download );
			return click.call( this );
		};
	} );
	const texts = {};
	for ( const name of [ 'Export XML', 'Export RAPID', 'Save job' ] ) {
		const [ file ] = await Promise.all( [ page.waitForEvent( 'download' ), page.getByRole( 'button', { name, exact: true } ).click() ] );
		texts[ name ] = readFileSync( await file.path(), 'utf8' );
		assert.ok( [ `${stem}.xml`, `${stem}.mod`, `${stem}-job.json` ].includes( file.suggestedFilename() ), file.suggestedFilename() );
	}
	assert.deepEqual( await page.evaluate( () => window.__downloads ), [ `${stem}.xml`, `${stem}.mod`, `${stem}-job.json` ] );
	const module = /^MODULE (\S+)$/m.exec( texts[ 'Export RAPID' ] )[ 1 ];
	assert.match( module, /^[A-Za-z][A-Za-z0-9_]{0,31}$/, `RAPID module name ${module}` );
	for ( const m of texts[ 'Export RAPID' ].matchAll( /^\s*(?:CONST|PERS|VAR)\s+\w+\s+(\S+?)\s*:=/gm ) ) assert.match( m[ 1 ], /^[A-Za-z][A-Za-z0-9_]{0,31}$/ );
	const cad = /<source cad="([^"]*)"/.exec( texts[ 'Export XML' ] )[ 1 ];
	assert.doesNotMatch( cad, /[<>"]/, `the XML's cad attribute is escaped: ${cad}` );
	hostileXml = texts[ 'Export XML' ];
	await page.screenshot( { path: join( OUTPUT, 'hostile-name.png' ) } );
} );

// XML 1.0 allows no C0 control character but tab, newline and return, not even escaped; the
// core's XML writer (export::xml) replaces them (and bidi overrides) with "_".
test( 'the XML stays well-formed when the CAD file name holds a control character', () => {
	assert.ok( hostileXml, 'the previous test wrote it' );
	const bad = /[\u0000-\u0008\u000b\u000c\u000e-\u001f]/.exec( hostileXml );
	assert.equal( bad, null, `a control character (U+${bad?.[ 0 ].charCodeAt( 0 ).toString( 16 ).padStart( 4, '0' )}) in the XML` );
} );
