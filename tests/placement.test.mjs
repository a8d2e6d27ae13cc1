// Placement without an initial pose in the browser (issue 17). The sample T-joint and its
// simulated scan, the CAD typed in far from the scan (300 mm and 120° off): Cancel during the
// progress leaves the placement as it was; Place automatically shows its progress bar and puts
// the part within 0.5 mm of the simulation's truth; Register is GO, and `weldpath plan` on the
// same files from the placement the page found (--initial-pose) writes the same XML byte for
// byte. A box (200 x 120 x 60 mm, a symmetry its corner view cannot break) with a weld point at
// a corner: the page asks "Choose the placement" (test-output/placement-ambiguous.png), lists
// the competing placements with the weld points' shift, and Register stays off until one is
// used.

import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, download, runCli, runAxe, assertClean, SAMPLE, OUTPUT } from './helpers.mjs';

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

const button = ( name ) => app.page.getByRole( 'button', { name, exact: true } );

/** The page's placement before registration (column-major). */
const pose = () => app.page.evaluate( () => window.weldpath.model.pose.slice() );

/** A column-major 4x4 applied to a point. */
const apply = ( m, p ) => [ 0, 1, 2 ].map( ( r ) => m[ r ] * p[ 0 ] + m[ 4 + r ] * p[ 1 ] + m[ 8 + r ] * p[ 2 ] + m[ 12 + r ] );
const distance = ( a, b ) => Math.hypot( ...a.map( ( v, i ) => v - b[ i ] ) );

/** Types a placement into the pose fields and applies it. */
async function typePose( values ) {
	const fields = [ 'x (mm)', 'y (mm)', 'z (mm)', 'rx (deg)', 'ry (deg)', 'rz (deg)' ];
	for ( const [ i, f ] of fields.entries() ) await app.page.getByLabel( `Placement ${f}`, { exact: true } ).fill( String( values[ i ] ) );
	await button( 'Apply placement' ).click();
}

/** Waits until the page is idle (no step running). */
const idle = () => app.page.waitForFunction( () => window.weldpath.model.busy === null, null, { timeout: 180_000, polling: 50 } );

test( 'sample T-joint far from its scan: Cancel keeps the placement; Place automatically, Register GO, the CLI\'s XML', async () => {
	const page = app.page;
	await typePose( [ 300, -150, 40, 20, 0, 120 ] );
	const far = await pose();
	assert.ok( Math.abs( far[ 12 ] - 300 ) < 1e-9, 'the typed placement' );

	// Cancel while the progress bar shows: the part stays where it was.
	await button( 'Place automatically' ).click();
	const progress = page.getByRole( 'progressbar', { name: 'Placement progress' } );
	await progress.waitFor( { timeout: 60_000 } );
	await button( 'Cancel' ).click();
	await idle();
	assert.match( await page.getByRole( 'alert' ).innerText(), /Placement cancelled/ );
	assert.deepEqual( await pose(), far, 'a cancelled placement moved the part' );

	// Placed from nothing: the progress bar with its value, then the part on the scan.
	const t0 = Date.now();
	await button( 'Place automatically' ).click();
	await progress.waitFor( { timeout: 60_000 } );
	const seen = await progress.getAttribute( 'aria-valuenow' );
	assert.ok( seen !== null && Number( seen ) >= 0 && Number( seen ) <= 1, `aria-valuenow ${seen}` );
	await idle();
	const placeMs = Date.now() - t0;
	const message = await page.getByRole( 'alert' ).innerText();
	assert.match( message, /Placed automatically: \d+\.\d % of the scan fits/, message );
	const placed = await pose();
	const truth = JSON.parse( readFileSync( join( SAMPLE, 'expected.json' ), 'utf8' ) ).robot_from_cad;
	const truthCols = [ 0, 1, 2, 3 ].flatMap( ( c ) => [ 0, 1, 2, 3 ].map( ( r ) => truth[ r * 4 + c ] ) );
	// The CAD's weld area and its far corners where the truth puts them (before Register's ICP).
	for ( const p of [ [ 0, 8, 13 ], [ 120, 80, 0 ], [ - 120, - 80, 0 ], [ 60, 0, 90 ] ] ) {
		const off = distance( apply( placed, p ), apply( truthCols, p ) );
		assert.ok( off < 0.5, `CAD point ${p} is ${off.toFixed( 3 )} mm from the truth after placement` );
	}
	assert.equal( await button( 'Undo' ).isEnabled(), true, 'the placement is an undoable edit' );

	await button( 'Register' ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	const xml = await download( page, 'Export XML' );

	// The CLI on the same files from the placement the page found.
	const dir = mkdtempSync( join( tmpdir(), 'weldpath-placement-' ) );
	const posePath = join( dir, 'initial-pose.json' );
	const rowMajor = [ 0, 1, 2, 3 ].flatMap( ( r ) => [ 0, 1, 2, 3 ].map( ( c ) => placed[ c * 4 + r ] ) );
	writeFileSync( posePath, JSON.stringify( rowMajor ) );
	const cli = runCli( { cad: join( SAMPLE, 'tjoint.stl' ), scans: [ join( SAMPLE, 'scan.ply' ) ], job: join( SAMPLE, 'job.json' ), extra: [ '--initial-pose', posePath ] } );
	writeFileSync( join( OUTPUT, 'placement-browser.xml' ), xml.text );
	writeFileSync( join( OUTPUT, 'placement-cli.xml' ), cli.xml );
	assert.equal( xml.text, cli.xml, 'XML: browser (placed automatically) and CLI from the same pose' );
	const timing = await page.evaluate( () => window.weldpath.timings.place );
	console.log( `# placement of the sample T-joint in the page: ${Math.round( timing.ms )} ms in the worker (${timing.candidates} candidates), ${placeMs} ms from the click to idle` );
} );

/** A box 200 x 120 x 60 mm about the origin as ASCII STL (outward windings). */
function boxStl( [ hx, hy, hz ] ) {
	const v = ( x, y, z ) => [ x * hx, y * hy, z * hz ];
	// Each face: its outward normal and its corners counter-clockwise seen from outside.
	const faces = [
		[ [ 1, 0, 0 ], [ v( 1, - 1, - 1 ), v( 1, 1, - 1 ), v( 1, 1, 1 ), v( 1, - 1, 1 ) ] ],
		[ [ - 1, 0, 0 ], [ v( - 1, - 1, - 1 ), v( - 1, - 1, 1 ), v( - 1, 1, 1 ), v( - 1, 1, - 1 ) ] ],
		[ [ 0, 1, 0 ], [ v( - 1, 1, - 1 ), v( - 1, 1, 1 ), v( 1, 1, 1 ), v( 1, 1, - 1 ) ] ],
		[ [ 0, - 1, 0 ], [ v( - 1, - 1, - 1 ), v( 1, - 1, - 1 ), v( 1, - 1, 1 ), v( - 1, - 1, 1 ) ] ],
		[ [ 0, 0, 1 ], [ v( - 1, - 1, 1 ), v( 1, - 1, 1 ), v( 1, 1, 1 ), v( - 1, 1, 1 ) ] ],
		[ [ 0, 0, - 1 ], [ v( - 1, - 1, - 1 ), v( - 1, 1, - 1 ), v( 1, 1, - 1 ), v( 1, - 1, - 1 ) ] ],
	];
	const lines = [ 'solid box' ];
	for ( const [ n, [ a, b, c, d ] ] of faces ) {
		for ( const tri of [ [ a, b, c ], [ a, c, d ] ] ) {
			lines.push( ` facet normal ${n.join( ' ' )}`, '  outer loop', ...tri.map( ( p ) => `   vertex ${p.join( ' ' )}` ), '  endloop', ' endfacet' );
		}
	}
	lines.push( 'endsolid box', '' );
	return lines.join( '\n' );
}

/** The box at `offset` (robot frame) as a scanner at `eye` sees it: the three faces turned to
 * the eye, a 2 mm grid with ±0.05 mm of seeded noise along each face's normal (a convex part:
 * a face turned to the eye is seen whole). */
function boxScan( half, offset, eye ) {
	let state = 12345;
	const noise = () => {
		state = ( state * 1103515245 + 12345 ) % 2147483648;
		return ( state / 2147483648 - 0.5 ) * 0.1;
	};
	const out = [];
	for ( let axis = 0; axis < 3; axis ++ ) {
		const [ u, w ] = [ 0, 1, 2 ].filter( ( k ) => k !== axis );
		const sign = Math.sign( eye[ axis ] - offset[ axis ] );
		for ( let a = - half[ u ]; a <= half[ u ] + 1e-9; a += 2 ) {
			for ( let b = - half[ w ]; b <= half[ w ] + 1e-9; b += 2 ) {
				const p = [ 0, 0, 0 ];
				p[ axis ] = sign * half[ axis ] + noise();
				p[ u ] = a;
				p[ w ] = b;
				out.push( p.map( ( x, k ) => ( x + offset[ k ] ).toFixed( 4 ) ).join( ' ' ) );
			}
		}
	}
	return out.join( '\n' ) + '\n';
}

test( 'a symmetric box seen at a corner, a weld point at a corner: the page asks to choose; Register waits, then GO and the XML from the chosen one', async () => {
	const page = app.page;
	const half = [ 100, 60, 30 ];
	const offset = [ 40, 25, 10 ];
	const back = [ 0.5, 0.45, 0.75 ].map( ( v, _, a ) => v / Math.hypot( ...a ) );
	const target = half.map( ( h, k ) => offset[ k ] + 0.6 * h );
	const eye = target.map( ( t, k ) => t + 500 * back[ k ] );
	const weld = [ 90, 50, 30 ];
	const job = {
		weldpath_job: 1,
		clicks: [ { origin: [ 90, 50, 200 ], direction: [ 0, 0, - 1 ] } ],
		view: { eye, target, up: [ 0, 0, 1 ], fov_y_deg: 45, width: 1024, height: 768, near: 100, far: 1500 },
	};
	// A new job first (the sample's points would be cleared by another part: asked, accepted).
	page.on( 'dialog', ( d ) => d.accept() );
	await button( 'New job' ).click();
	await page.waitForFunction( () => ! window.weldpath.model.cad && ! window.weldpath.model.scan && window.weldpath.model.busy === null, null, { timeout: 30_000 } );
	await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( { name: 'box.stl', mimeType: 'model/stl', buffer: Buffer.from( boxStl( half ) ) } );
	await page.locator( '#cad-info' ).filter( { hasText: /box\.stl/ } ).waitFor( { timeout: 60_000 } );
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( { name: 'box-scan.xyz', mimeType: 'text/plain', buffer: Buffer.from( boxScan( half, offset, eye ) ) } );
	await page.locator( '#scan-info' ).filter( { hasText: /box-scan\.xyz/ } ).waitFor( { timeout: 60_000 } );
	await page.getByLabel( 'Job', { exact: true } ).setInputFiles( { name: 'box-job.json', mimeType: 'application/json', buffer: Buffer.from( JSON.stringify( job ) ) } );
	await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 1, null, { timeout: 30_000 } );
	await idle();
	const before = await pose();

	await button( 'Place automatically' ).click();
	const dialog = page.getByRole( 'dialog', { name: 'Choose the placement' } );
	await dialog.waitFor( { timeout: 180_000 } );
	await idle();
	const choice = await page.evaluate( () => window.weldpath.model.placementChoice );
	assert.ok( choice.placements.length >= 2, `${choice.placements.length} placements listed` );
	// Best first, each with its fitness and how far it puts the weld point from the best's.
	assert.equal( choice.placements[ 0 ].weldShiftMm, 0 );
	for ( const p of choice.placements.slice( 1 ) ) assert.ok( p.weldShiftMm > 1, `a competing placement moves the weld point ${p.weldShiftMm} mm` );
	const options = dialog.getByRole( 'listitem' );
	assert.equal( await options.count(), choice.placements.length );
	assert.match( await options.nth( 1 ).innerText(), /weld points up to \d+\.\d mm from the best fit's/ );
	// One of them is the truth (the weld point where the scanned box has it).
	const truthWeld = weld.map( ( v, k ) => v + offset[ k ] );
	const right = choice.placements.findIndex( ( p ) => distance( apply( p.robotFromCad, weld ), truthWeld ) < 0.5 );
	assert.ok( right >= 0, 'no listed placement at the truth' );
	// Nothing is GO before a choice: Register is off, the part has not moved.
	assert.equal( await button( 'Register' ).isDisabled(), true, 'Register before a choice' );
	assert.doesNotMatch( await page.getByRole( 'status' ).first().innerText(), /\bGO\b/ );
	assert.deepEqual( await pose(), before );
	await page.screenshot( { path: join( OUTPUT, 'placement-ambiguous.png' ) } );
	const axe = await runAxe( page );
	assert.deepEqual( axe.bad, [], 'axe-core with the dialog open' );

	// Preview a competitor: the part is drawn there; then use the right one.
	const other = right === 0 ? 1 : 0;
	await dialog.getByRole( 'button', { name: `Preview placement ${other + 1}`, exact: true } ).click();
	const drawn = await page.evaluate( () => window.weldpath.model.displayPose.slice() );
	assert.deepEqual( drawn, choice.placements[ other ].robotFromCad );
	await dialog.getByRole( 'button', { name: 'Use this placement', exact: true } ).nth( right ).click();
	await dialog.waitFor( { state: 'hidden' } );
	assert.deepEqual( await pose(), choice.placements[ right ].robotFromCad );
	assert.equal( await button( 'Register' ).isEnabled(), true, 'Register once a placement is chosen' );

	// The chosen placement goes through the chain: Register is GO, the weld point where the
	// scanned box has it, and the XML exported.
	await button( 'Register' ).click();
	assert.match( await waitForVerdict( page ), /^GO\b/ );
	const xml = await download( page, 'Export XML' );
	const welds = [ ...xml.text.matchAll( /<weld\b[^>]*\bx="([^"]+)"[^>]*\by="([^"]+)"[^>]*\bz="([^"]+)"/g ) ].map( ( m ) => m.slice( 1, 4 ).map( Number ) );
	assert.equal( welds.length, 1, 'one weld point in the XML' );
	const off = distance( welds[ 0 ], truthWeld );
	assert.ok( off < 0.1, `the exported weld point is ${off.toFixed( 3 )} mm from the truth` );
} );

test( 'Place by three points: three taps on the CAD, three on the scan; Esc cancels', async () => {
	const page = app.page;
	// The box of the test before, its true placement a translation by `offset`; the CAD moved
	// aside (a translation too, so a scan point's place in the CAD frame is a subtraction).
	const offset = [ 40, 25, 10 ];
	const aside = [ - 260, 0, 0 ];
	await typePose( [ ...aside, 0, 0, 0 ] );
	await button( 'Fit view' ).click();
	const before = await pose();
	const tap = async ( cadPoint ) => {
		const [ x, y ] = await page.evaluate( ( p ) => window.weldpath.viewer.screenOf( p ), cadPoint );
		await page.mouse.click( x, y );
	};
	const cadPoints = [ [ 60, 30, 30 ], [ - 70, 30, 30 ], [ 60, - 40, 30 ] ];
	// The same points of the real part, on the scan (robot frame), drawn where the CAD frame
	// (at `aside`) has them.
	const onScan = cadPoints.map( ( p ) => p.map( ( v, k ) => v + offset[ k ] - aside[ k ] ) );

	// Esc after one tap: nothing moves.
	await button( 'Place by three points' ).click();
	await tap( cadPoints[ 0 ] );
	await page.waitForFunction( () => window.weldpath.model.threePoints?.cad.length === 1 );
	await page.keyboard.press( 'Escape' );
	assert.match( await page.getByRole( 'alert' ).innerText(), /Place by three points cancelled/ );
	assert.equal( await button( 'Place by three points' ).getAttribute( 'aria-pressed' ), 'false' );
	assert.deepEqual( await pose(), before );

	await button( 'Place by three points' ).click();
	for ( const [ k, p ] of cadPoints.entries() ) {
		await tap( p );
		await page.waitForFunction( ( n ) => window.weldpath.model.threePoints?.cad.length === n, k + 1 );
	}
	assert.match( await page.locator( '#step' ).innerText(), /matching point 1 of 3 on the scan/ );
	for ( const p of onScan ) await tap( p );
	await page.waitForFunction( () => window.weldpath.model.tool === 'none' && window.weldpath.model.busy === null, null, { timeout: 60_000 } );
	const message = await page.getByRole( 'alert' ).innerText();
	assert.match( message, /Placed by three points: \d+\.\d % of the scan fits/, message );
	const placed = await pose();
	for ( const p of [ [ 90, 50, 30 ], [ - 100, - 60, - 30 ] ] ) {
		const off = distance( apply( placed, p ), p.map( ( v, k ) => v + offset[ k ] ) );
		assert.ok( off < 0.5, `box point ${p} is ${off.toFixed( 3 )} mm from the truth` );
	}
} );

test( 'a scan of one plane is refused naming what to scan; the part does not move', async () => {
	const page = app.page;
	const before = await pose();
	const plane = [];
	for ( let x = 0; x <= 100; x += 2 ) for ( let y = 0; y <= 100; y += 2 ) plane.push( `${x} ${y} 40` );
	await page.getByLabel( 'Scan', { exact: true } ).setInputFiles( { name: 'plane.xyz', mimeType: 'text/plain', buffer: Buffer.from( plane.join( '\n' ) + '\n' ) } );
	await page.locator( '#scan-info' ).filter( { hasText: /plane\.xyz/ } ).waitFor( { timeout: 60_000 } );
	await idle();
	await button( 'Place automatically' ).click();
	await page.getByRole( 'alert' ).filter( { hasText: /too little to place it/ } ).waitFor( { timeout: 60_000 } );
	await idle();
	const message = await page.getByRole( 'alert' ).innerText();
	assert.match( message, /scan so that at least two faces meeting at an angle are in view/, message );
	assert.match( message, /plane\.xyz/, 'the message names the scan' );
	assert.deepEqual( await pose(), before );
	assert.equal( await page.getByRole( 'dialog', { name: 'Choose the placement' } ).isVisible(), false );
} );
