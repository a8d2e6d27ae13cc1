// Shared by the end-to-end tests: serve dist/, launch the system's headless Chromium through
// playwright-core (it downloads no browser), record every request (pages, workers, the service
// worker) and every Content-Security-Policy violation, run the native CLI.

import assert from 'node:assert/strict';
import { chromium } from 'playwright-core';
import { execFileSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serve } from './serve.mjs';

export const ROOT = join( dirname( fileURLToPath( import.meta.url ) ), '..' );
export const DIST = join( ROOT, 'dist' );
export const SAMPLE = join( DIST, 'sample' );
export const OUTPUT = join( ROOT, 'test-output' );
export const CLI = join( ROOT, 'target', 'release', 'weldpath' );
export const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
const AXE = join( ROOT, 'node_modules', 'axe-core', 'axe.min.js' );

// Runs in every page before its scripts: keeps the page's CSP violations for cspViolations().
function recordViolations() {
	window.__cspViolations = [];
	document.addEventListener( 'securitypolicyviolation', ( e ) => {
		window.__cspViolations.push( `${e.effectiveDirective} blocked ${e.blockedURI || 'inline'} (${e.sourceFile}:${e.lineNumber})` );
	} );
}

/** Serves dist/ on a free port and opens a page on it. Returns handles and the request log.
 * `app.newPage()` opens another page in the same browser profile (same storage, same service
 * worker): a reload after the tab was closed. `viewport` and `deviceScaleFactor`: the screen
 * (a tablet: 1280 x 800 or 800 x 1280 at 2). */
export async function openApp( { touch = false, query = '', beforeGoto = null, dir = DIST, viewport = { width: 1280, height: 800 }, deviceScaleFactor = 1 } = {} ) {
	if ( ! existsSync( join( DIST, 'index.html' ) ) ) throw new Error( 'dist/ is missing: run `make dist`' );
	mkdirSync( OUTPUT, { recursive: true } );
	const { server, url } = await serve( dir, 0 );
	const browser = await chromium.launch( {
		executablePath: CHROMIUM,
		args: [ '--disable-background-networking', '--disable-component-update', '--no-first-run', '--use-angle=swiftshader', '--enable-unsafe-swiftshader' ],
	} );
	const context = await browser.newContext( {
		viewport,
		deviceScaleFactor,
		hasTouch: touch,
		isMobile: false,
		acceptDownloads: true,
	} );
	await context.addInitScript( recordViolations );
	const requests = [];
	const sent = []; // requests other than GET or HEAD, or with a body: none is expected
	const logs = [];
	const pages = [];
	context.on( 'request', ( r ) => {
		requests.push( r.url() );
		if ( ! [ 'GET', 'HEAD' ].includes( r.method() ) || r.postDataBuffer() ) sent.push( `${r.method()} ${r.url()}` );
	} );
	context.on( 'serviceworker', ( w ) => w.on( 'console', ( m ) => logs.push( `${m.type()}: [sw] ${m.text()}` ) ) );
	const watch = ( page ) => {
		pages.push( page );
		page.on( 'request', ( r ) => requests.push( r.url() ) );
		page.on( 'console', ( m ) => logs.push( `${m.type()}: ${m.text()}` ) );
		page.on( 'pageerror', ( e ) => logs.push( `pageerror: ${e.message}` ) );
		page.on( 'worker', ( w ) => w.on( 'console', ( m ) => logs.push( `${m.type()}: [worker] ${m.text()}` ) ) );
		return page;
	};
	const page = watch( await context.newPage() );
	const origin = new URL( url ).origin;
	if ( beforeGoto ) await beforeGoto( { context, page, origin } );
	const t0 = Date.now();
	await page.goto( url + query );
	const app = { browser, context, page, url, origin, server, requests, sent, logs, pages, t0 };
	app.newPage = async ( q = query ) => {
		app.page = watch( await context.newPage() );
		await app.page.goto( url + q );
		return app.page;
	};
	app.close = async () => {
		await browser.close();
		await new Promise( ( r ) => server.close( r ) );
	};
	return app;
}

/** The CSP violations seen: the pages' securitypolicyviolation events and the console's
 * "Refused to ..." reports (workers report there). */
export async function cspViolations( app ) {
	const seen = [];
	for ( const page of app.pages ) {
		if ( page.isClosed() ) continue;
		seen.push( ...await page.evaluate( () => window.__cspViolations ?? [] ).catch( () => [] ) );
	}
	app.closedViolations ??= [];
	seen.push( ...app.closedViolations );
	seen.push( ...app.logs.filter( ( l ) => /Content Security Policy|Refused to /.test( l ) ) );
	return seen;
}

/** Closes a page as a person closes a tab (pagehide runs), keeping its CSP violations. */
export async function closePage( app, page = app.page ) {
	app.closedViolations ??= [];
	app.closedViolations.push( ...await page.evaluate( () => window.__cspViolations ?? [] ).catch( () => [] ) );
	await page.close( { runBeforeUnload: true } );
	if ( ! page.isClosed() ) await page.waitForEvent( 'close', { timeout: 10_000 } ).catch( () => {} );
}

/** After every test: nothing left the page's origin, nothing was sent (no request carried a
 * body or was other than GET/HEAD: files are never uploaded), and the CSP reported no
 * violation. */
export async function assertClean( app ) {
	if ( ! app ) return;
	assert.deepEqual( foreignRequests( app.requests, app.origin ), [], 'requests that left the origin' );
	assert.deepEqual( app.sent, [], 'requests that sent something' );
	assert.deepEqual( await cspViolations( app ), [], 'Content-Security-Policy violations' );
}

/** Requests that left the page's origin (blob: URLs of the page's own downloads are fine). */
export function foreignRequests( requests, origin ) {
	return requests.filter( ( u ) => ! ( u.startsWith( origin + '/' ) || u.startsWith( `blob:${origin}/` ) || u.startsWith( 'data:' ) ) );
}

export async function waitForSample( page, timeout = 120_000 ) {
	await page.waitForSelector( 'html[data-sample="shown"]', { timeout } );
}

/** Clicks a button and returns the text of the download it starts. */
export async function download( page, name ) {
	const [ file ] = await Promise.all( [
		page.waitForEvent( 'download', { timeout: 60_000 } ),
		page.getByRole( 'button', { name, exact: true } ).click(),
	] );
	const path = await file.path();
	return { name: file.suggestedFilename(), text: readFileSync( path, 'utf8' ) };
}

/** Runs `weldpath plan` on files (`extra`: more arguments, e.g. --calibration); returns the
 * XML, RAPID and report it wrote. */
export function runCli( { cad, scans, job, extra = [] } ) {
	if ( ! existsSync( CLI ) ) throw new Error( 'the CLI is missing: run `make dist` (it builds it)' );
	const dir = mkdtempSync( join( tmpdir(), 'weldpath-e2e-' ) );
	const args = [ 'plan' ];
	if ( cad ) args.push( '--cad', cad );
	for ( const s of scans ) args.push( '--scan', s );
	args.push( ...extra );
	args.push( '--job', job, '--out', join( dir, 'path.xml' ), '--rapid', join( dir, 'path.mod' ), '--report', join( dir, 'report.json' ) );
	const t0 = process.hrtime.bigint();
	const stdout = execFileSync( CLI, args, { encoding: 'utf8', cwd: SAMPLE } );
	const wallMs = Number( process.hrtime.bigint() - t0 ) / 1e6;
	return {
		stdout,
		wallMs,
		xml: readFileSync( join( dir, 'path.xml' ), 'utf8' ),
		rapid: readFileSync( join( dir, 'path.mod' ), 'utf8' ),
		report: JSON.parse( readFileSync( join( dir, 'report.json' ), 'utf8' ) ),
		dir,
	};
}

/** The verdict panel's text (role=status). */
export function verdictText( page ) {
	return page.getByRole( 'status' ).innerText();
}

/** Waits until the verdict panel shows GO or NO-GO; returns its text. */
export async function waitForVerdict( page, timeout = 180_000 ) {
	await page.waitForFunction( () => /\bGO\b/.test( document.querySelector( '[role=status]' )?.innerText ?? '' ), null, { timeout, polling: 100 } );
	return page.getByRole( 'status' ).innerText();
}

/** Counts animation frames from now until stop() (the page's frame rate). */
export async function startFrameCounter( page ) {
	await page.evaluate( () => {
		window.__frames = 0;
		window.__framesStop = false;
		window.__framesT0 = performance.now();
		const tick = () => {
			window.__frames ++;
			if ( ! window.__framesStop ) requestAnimationFrame( tick );
		};
		requestAnimationFrame( tick );
	} );
	return async () => page.evaluate( () => {
		window.__framesStop = true;
		const s = ( performance.now() - window.__framesT0 ) / 1000;
		return { frames: window.__frames, seconds: s, fps: window.__frames / s };
	} );
}

/** The number of <point> elements and the attributes of <weldpath> and <registration>. */
export function parseXml( xml ) {
	const root = /<weldpath\b([^>]*)>/.exec( xml );
	const registration = /<registration\b([^>]*)>/.exec( xml );
	const attrs = ( text ) => Object.fromEntries( [ ...( text ?? '' ).matchAll( /(\w+)="([^"]*)"/g ) ].map( ( m ) => [ m[ 1 ], m[ 2 ] ] ) );
	const path = /<path\b([^>]*)>/.exec( xml );
	return {
		root: root ? attrs( root[ 1 ] ) : null,
		registration: registration ? attrs( registration[ 1 ] ) : null,
		path: path ? attrs( path[ 1 ] ) : null,
		points: ( xml.match( /<point\b/g ) ?? [] ).length,
	};
}

// The tablet rules (issue 13), shared by the suites that check them.

/** Interactive elements on screen (boxes clipped by the window and their scroll containers):
 * the smallest size, the smallest gap between two of them, and the offenders; measured with the
 * side panel scrolled from its top to its end, one screen at a time (then back where it was). */
export async function measureTargets( page ) {
	const positions = await page.evaluate( () => {
		const side = document.getElementById( 'side' );
		const out = [];
		for ( let y = 0; y < side.scrollHeight; y += Math.max( 100, side.clientHeight - 60 ) ) out.push( y );
		return { list: out, was: side.scrollTop };
	} );
	const all = { seen: new Set(), smallest: { size: Infinity }, closest: { gap: Infinity } };
	for ( const y of positions.list ) {
		await page.evaluate( ( top ) => {
			document.getElementById( 'side' ).scrollTop = top;
		}, y );
		const one = await measureTargetsHere( page );
		one.names.forEach( ( n ) => all.seen.add( n ) );
		if ( one.smallest.size < all.smallest.size ) all.smallest = one.smallest;
		if ( one.closest.gap < all.closest.gap ) all.closest = one.closest;
	}
	await page.evaluate( ( top ) => {
		document.getElementById( 'side' ).scrollTop = top;
	}, positions.was );
	return { count: all.seen.size, smallest: all.smallest, closest: all.closest };
}

/** The same without clipping, as the page stands (every visible control's whole box, also the
 * parts scrolled out of the panel): right after Register nothing is scrolled out above the
 * verdict, so even this stricter measure holds. */
export function measureTargetsWhole( page ) {
	return measureTargetsHere( page, false );
}

export function measureTargetsHere( page, clipped = true ) {
	return page.evaluate( ( clipped ) => {
		const selector = 'button, input, select, textarea, a[href], [tabindex]:not([tabindex="-1"]), [role=button]';
		const clip = ( el ) => {
			let r = el.getBoundingClientRect();
			let box = { left: r.left, top: r.top, right: r.right, bottom: r.bottom };
			const cut = ( c ) => {
				box = { left: Math.max( box.left, c.left ), top: Math.max( box.top, c.top ), right: Math.min( box.right, c.right ), bottom: Math.min( box.bottom, c.bottom ) };
			};
			if ( ! clipped ) return box;
			cut( { left: 0, top: 0, right: innerWidth, bottom: innerHeight } );
			for ( let p = el.parentElement; p; p = p.parentElement ) {
				const o = getComputedStyle( p );
				if ( /(auto|scroll|hidden)/.test( o.overflowY + o.overflowX ) ) cut( p.getBoundingClientRect() );
			}
			return box;
		};
		const items = [ ...document.querySelectorAll( selector ) ]
			.filter( ( el ) => el.checkVisibility( { visibilityProperty: true } ) && ! el.closest( '[inert]' ) )
			.map( ( el ) => ( { el, rect: el.getBoundingClientRect(), box: clip( el ) } ) )
			.filter( ( { box } ) => box.right - box.left > 0 && box.bottom - box.top > 0 );
		const name = ( el ) => el.id || el.getAttribute( 'aria-label' ) || el.textContent.trim().slice( 0, 30 ) || el.tagName;
		let smallest = { size: Infinity };
		for ( const { el, rect } of items ) {
			const size = Math.min( rect.width, rect.height );
			if ( size < smallest.size ) smallest = { size, name: name( el ), width: rect.width, height: rect.height };
		}
		let closest = { gap: Infinity };
		for ( let i = 0; i < items.length; i ++ ) {
			for ( let j = i + 1; j < items.length; j ++ ) {
				const a = items[ i ].box;
				const b = items[ j ].box;
				const dx = Math.max( 0, b.left - a.right, a.left - b.right );
				const dy = Math.max( 0, b.top - a.bottom, a.top - b.bottom );
				const gap = Math.max( dx, dy );
				if ( gap < closest.gap ) closest = { gap, a: name( items[ i ].el ), b: name( items[ j ].el ) };
			}
		}
		return { names: items.map( ( { el } ) => name( el ) ), smallest, closest };
	}, clipped );
}

/** The computed font size of every visible element with text of its own, and of every
 * control: the smallest, and the verdict's figures (its table cells and the banner). */
export function measureFonts( page ) {
	return page.evaluate( () => {
		const all = [ ...document.querySelectorAll( 'body *' ) ].filter( ( el ) => el.checkVisibility( { visibilityProperty: true } ) );
		const texty = all.filter( ( el ) => [ ...el.childNodes ].some( ( n ) => n.nodeType === Node.TEXT_NODE && n.textContent.trim() ) || el.matches( 'button, input, select, textarea' ) );
		let smallest = { size: Infinity };
		for ( const el of texty ) {
			const size = parseFloat( getComputedStyle( el ).fontSize );
			if ( size < smallest.size ) smallest = { size, what: `${el.tagName.toLowerCase()}#${el.id} "${el.textContent.trim().slice( 0, 40 )}"` };
		}
		const figures = [ ...document.querySelectorAll( '#verdict tbody td, #verdict-banner, #verdict .big' ) ].filter( ( el ) => el.checkVisibility() && el.textContent.trim() );
		const verdictFigures = Math.min( ...figures.map( ( el ) => parseFloat( getComputedStyle( el ).fontSize ) ) );
		return { count: texty.length, smallest, verdictFigures, figureCount: figures.length };
	} );
}

/** axe-core in the page (injected from node_modules): the serious and critical violations,
 * and the lowest text contrast it measured. */
export async function runAxe( page ) {
	// Evaluated through the DevTools protocol: the page's Content-Security-Policy (scripts of its
	// own origin only) stays on, and axe-core needs no copy in dist/.
	await page.evaluate( readFileSync( AXE, 'utf8' ) );
	return page.evaluate( async () => {
		const results = await window.axe.run( document, { resultTypes: [ 'violations', 'passes' ] } );
		const bad = results.violations.filter( ( v ) => v.impact === 'serious' || v.impact === 'critical' )
			.map( ( v ) => `${v.id} (${v.impact}): ${v.nodes.slice( 0, 3 ).map( ( n ) => n.target.join( ' ' ) ).join( ', ' )}` );
		const ratios = results.passes.filter( ( p ) => p.id === 'color-contrast' ).flatMap( ( p ) => p.nodes )
			.flatMap( ( n ) => n.any.map( ( c ) => c.data?.contrastRatio ) ).filter( Number.isFinite );
		return { bad, minContrast: Math.min( ...ratios ), contrastNodes: ratios.length, violations: results.violations.map( ( v ) => `${v.id}:${v.impact}` ) };
	} );
}
