// Shared by the end-to-end tests: serve dist/, launch the system's headless Chromium through
// playwright-core (it downloads no browser), record every request, run the native CLI.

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

/** Serves dist/ on a free port and opens a page on it. Returns handles and the request log. */
export async function openApp( { touch = false, query = '' } = {} ) {
	if ( ! existsSync( join( DIST, 'index.html' ) ) ) throw new Error( 'dist/ is missing: run `make dist`' );
	mkdirSync( OUTPUT, { recursive: true } );
	const { server, url } = await serve( DIST, 0 );
	const browser = await chromium.launch( {
		executablePath: CHROMIUM,
		args: [ '--disable-background-networking', '--disable-component-update', '--no-first-run', '--use-angle=swiftshader', '--enable-unsafe-swiftshader' ],
	} );
	const context = await browser.newContext( {
		viewport: { width: 1280, height: 800 },
		hasTouch: touch,
		isMobile: false,
		acceptDownloads: true,
	} );
	const page = await context.newPage();
	const requests = [];
	const logs = [];
	page.on( 'request', ( r ) => requests.push( r.url() ) );
	context.on( 'request', ( r ) => requests.push( r.url() ) );
	page.on( 'console', ( m ) => logs.push( `${m.type()}: ${m.text()}` ) );
	page.on( 'pageerror', ( e ) => logs.push( `pageerror: ${e.message}` ) );
	const origin = new URL( url ).origin;
	const t0 = Date.now();
	await page.goto( url + query );
	const close = async () => {
		await browser.close();
		await new Promise( ( r ) => server.close( r ) );
	};
	return { browser, context, page, url, origin, requests, logs, t0, close };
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

/** Runs `weldpath plan` on files; returns the XML, RAPID and report it wrote. */
export function runCli( { cad, scans, job } ) {
	if ( ! existsSync( CLI ) ) throw new Error( 'the CLI is missing: run `make dist` (it builds it)' );
	const dir = mkdtempSync( join( tmpdir(), 'weldpath-e2e-' ) );
	const args = [ 'plan' ];
	if ( cad ) args.push( '--cad', cad );
	for ( const s of scans ) args.push( '--scan', s );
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
