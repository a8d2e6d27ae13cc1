// The tablet journey (issue 13): a 1280 x 800 and an 800 x 1280 touch screen at device scale 2,
// one page per orientation. On the sample job and on a generated NO-GO job: after Register the
// verdict banner is inside the window and the panel shows the verdict (every check with pass or
// fail, the failed first); every control on screen is at least 48 x 48 px and 8 px from its
// neighbours; text is 15 px or more (the verdict's figures 18 px or more); axe-core (from
// node_modules, no CDN) finds no serious or critical violation. In landscape also: replacing the
// CAD model with points open asks, and Undo brings the model and its points back; Move point
// moves one point and ends, a tap on a marker selects; a text file named .stl is "not an STL
// file", and that error goes once a CAD model opens. Screenshots go to test-output/.

import { test, before, after, afterEach, describe } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync, mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { openApp, waitForSample, waitForVerdict, assertClean, measureTargets, measureTargetsWhole, measureFonts, runAxe, ROOT, SAMPLE, OUTPUT } from './helpers.mjs';

/** A CAD model that is another part: the sample T-joint with its web leaning 6 deg. */
const OTHER_CAD = join( ROOT, 'crate', 'tests', 'cases', 'no-go', 'tjoint-lean.stl' );
const figures = {};

/** The sample job with a sixth click on the underside of the base, which the scanner never
 * saw: that point cannot be moved onto the scan, so the job is NO-GO. */
function noGoJob() {
	const job = JSON.parse( readFileSync( join( SAMPLE, 'job.json' ), 'utf8' ) );
	job.clicks.push( { origin: [ 0, 20, - 400 ], direction: [ 0, 0, 1 ] } );
	const dir = mkdtempSync( join( tmpdir(), 'weldpath-tablet-' ) );
	const path = join( dir, 'nogo-job.json' );
	writeFileSync( path, JSON.stringify( job ) );
	return path;
}

/** The verdict banner's box lies inside the window. */
async function assertBannerInView( page, pattern, badge ) {
	const banner = page.locator( '#verdict-banner' );
	await banner.waitFor( { state: 'visible', timeout: 30_000 } );
	assert.match( await banner.innerText(), pattern );
	const box = await banner.boundingBox();
	const size = page.viewportSize();
	assert.ok( box.x >= 0 && box.y >= 0 && box.x + box.width <= size.width && box.y + box.height <= size.height, `banner at ${JSON.stringify( box )} in ${JSON.stringify( size )}` );
	assert.match( await page.locator( '#toolbar-verdict' ).innerText(), badge );
	return box;
}

/** The verdict heading is inside the side panel's visible part and the window. */
async function assertVerdictShown( page ) {
	const inView = await page.evaluate( () => {
		const h = document.getElementById( 'verdict-heading' ).getBoundingClientRect();
		const side = document.getElementById( 'side' ).getBoundingClientRect();
		return h.top >= side.top - 1 && h.bottom <= side.bottom + 1 && h.bottom <= innerHeight;
	} );
	assert.ok( inView, 'the verdict section is scrolled into view' );
}

/** Every check is a row with pass or fail; the failed rows come first. */
async function verdictRows( page ) {
	return page.locator( '#verdict tbody tr' ).evaluateAll( ( rows ) => rows.map( ( r ) => [ ...r.children ].map( ( c ) => c.textContent ) ) );
}

for ( const [ orientation, viewport ] of [ [ 'landscape', { width: 1280, height: 800 } ], [ 'portrait', { width: 800, height: 1280 } ] ] ) {
	describe( `issue 13: tablet ${orientation} ${viewport.width} x ${viewport.height}`, () => {
		let app;
		const button = ( name ) => app.page.getByRole( 'button', { name, exact: true } );
		const clicks = () => app.page.evaluate( () => JSON.stringify( window.weldpath.model.clicks ) );
		const tap = async ( [ x, y ] ) => app.page.touchscreen.tap( x, y );
		const screenOfCad = ( p ) => app.page.evaluate( ( q ) => window.weldpath.viewer.screenOf( q ), p );
		const figs = figures[ orientation ] = {};

		before( async () => {
			app = await openApp( { touch: true, viewport, deviceScaleFactor: 2 } );
			await waitForSample( app.page );
		} );

		after( async () => {
			if ( app ) {
				if ( process.env.WELDPATH_E2E_LOGS ) console.log( app.logs.join( '\n' ) );
				await app.close();
			}
		} );

		afterEach( () => assertClean( app ) );

		test( 'the step line says what to do next; a disabled button says why', async () => {
			const page = app.page;
			assert.match( await page.locator( '#step' ).innerText(), /^3 of 5: .*Compute visibility/ );
			assert.equal( await button( 'Export XML' ).isDisabled(), true );
			assert.match( await button( 'Export XML' ).getAttribute( 'title' ), /needs a GO verdict/ );
			assert.match( await page.getByRole( 'application' ).getAttribute( 'aria-label' ), /Keys: A add points/ );
			assert.equal( await page.locator( 'canvas' ).getAttribute( 'tabindex' ), '0' );
		} );

		test( 'sample job: after Register the GO banner is in the window and the panel shows the verdict', async () => {
			const page = app.page;
			await button( 'Register' ).click();
			assert.match( await waitForVerdict( page ), /^GO\b/ );
			figs.goBanner = await assertBannerInView( page, /^GO$/, /^GO$/ );
			await assertVerdictShown( page );
			const rows = await verdictRows( page );
			const checks = rows.filter( ( r ) => r[ 3 ] );
			assert.ok( checks.length >= 6, rows.join( ' | ' ) );
			assert.ok( checks.every( ( r ) => r[ 3 ] === 'pass' ), rows.join( ' | ' ) );
			assert.match( await page.locator( '#step' ).innerText(), /^5 of 5: GO/ );
			// A legend entry for everything drawn; the visible samples are hidden once registered.
			const legend = await page.locator( '#legend-items li' ).evaluateAll( ( l ) => l.map( ( li ) => li.dataset.key ) );
			for ( const key of [ 'cadDimmed', 'p1', 'p2', 'path', 'frames', 'weld' ] ) assert.ok( legend.includes( key ), `${key} in ${legend}` );
			assert.ok( ! legend.includes( 'visible' ) && ! legend.includes( 'scan' ), legend.join( ' ' ) );
			assert.equal( await page.locator( '#legend-scale' ).isVisible(), true );
			assert.equal( await button( 'Show visible samples' ).getAttribute( 'aria-pressed' ), 'false' );
			await button( 'Show visible samples' ).click();
			await page.waitForFunction( () => [ ...document.querySelectorAll( '#legend-items li' ) ].some( ( li ) => li.dataset.key === 'visible' ) );
			await button( 'Show visible samples' ).click();
			// The screenshot shows the page as Register left it: the verdict section in view.
			await page.locator( '#verdict-heading' ).scrollIntoViewIfNeeded();
			await page.waitForTimeout( 300 );
			await page.screenshot( { path: join( OUTPUT, `tablet-${orientation}-go.png` ) } );
		} );

		test( 'every control on screen is 48 x 48 px or more, 8 px or more from the next; text 15 px or more', async () => {
			// As after Register (the layer buttons pressed above scrolled the panel down).
			await app.page.evaluate( () => {
				document.getElementById( 'side' ).scrollTop = 0;
			} );
			const whole = await measureTargetsWhole( app.page );
			assert.ok( whole.names.length > 40 && whole.smallest.size >= 48 && whole.closest.gap >= 8, JSON.stringify( { ...whole, names: whole.names.length } ) );
			const targets = await measureTargets( app.page );
			const fonts = await measureFonts( app.page );
			figs.targets = targets;
			figs.fonts = fonts;
			console.log( `# ${orientation}: ${targets.count} controls on screen, smallest ${JSON.stringify( targets.smallest )}, closest ${JSON.stringify( targets.closest )}; smallest font ${JSON.stringify( fonts.smallest )} of ${fonts.count}, verdict figures ${fonts.verdictFigures} px` );
			assert.ok( targets.count > 40, `${targets.count} controls` );
			assert.ok( targets.smallest.size >= 48, JSON.stringify( targets.smallest ) );
			assert.ok( targets.closest.gap >= 8, JSON.stringify( targets.closest ) );
			assert.ok( fonts.smallest.size >= 15, JSON.stringify( fonts.smallest ) );
			assert.ok( fonts.figureCount >= 6 && fonts.verdictFigures >= 18, JSON.stringify( fonts ) );
		} );

		test( 'axe-core: no serious or critical violation', async () => {
			const axe = await runAxe( app.page );
			figs.axe = axe;
			console.log( `# ${orientation}: axe-core violations ${JSON.stringify( axe.violations )}; lowest text contrast ${axe.minContrast} over ${axe.contrastNodes} texts` );
			assert.deepEqual( axe.bad, [] );
			assert.ok( axe.minContrast >= 4.5, `contrast ${axe.minContrast}` );
		} );

		test( 'a generated NO-GO job: the banner names the failed check, the table shows every check, the failed first', async () => {
			const page = app.page;
			await page.getByLabel( 'Job', { exact: true } ).setInputFiles( noGoJob() );
			await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 6, null, { timeout: 30_000 } );
			assert.equal( await page.evaluate( () => document.getElementById( 'job-file' ).files[ 0 ]?.name ), 'nogo-job.json', 'the job input shows the job' );
			await button( 'Register' ).click();
			const text = await waitForVerdict( page );
			assert.match( text, /^NO-GO\b/ );
			// Counted from 1, as the list: the sixth point.
			assert.match( text, /point 6 could not be moved onto the scan/ );
			assert.doesNotMatch( text, /point 5 could not/ );
			await assertBannerInView( page, /^NO-GO: Points on the scan$/, /^NO-GO$/ );
			await assertVerdictShown( page );
			const rows = ( await verdictRows( page ) ).filter( ( r ) => r[ 3 ] );
			assert.deepEqual( rows[ 0 ], [ 'Points on the scan', 'not moved: point 6', 'all', 'fail' ] );
			assert.ok( rows.length >= 6 && rows.slice( 1 ).every( ( r ) => r[ 3 ] === 'pass' ), rows.join( ' | ' ) );
			for ( const name of [ 'Global RMSE', 'Local RMSE', 'Overlap', 'Part pinned down', 'Repeatable' ] ) assert.ok( rows.some( ( r ) => r[ 0 ] === name ), name );
			const legend = await page.locator( '#legend-items li' ).evaluateAll( ( l ) => l.map( ( li ) => li.dataset.key ) );
			assert.ok( legend.includes( 'failed' ) && legend.includes( 'weld' ), legend.join( ' ' ) );
			assert.match( await page.locator( '#step' ).innerText(), /^4 of 5: NO-GO \(Points on the scan\)/ );
			// The view's overlays never cover one another (the message box overlapped the legend),
			// with a long message up.
			await page.evaluate( () => window.weldpath.model.message( 'A long message to wrap: '.repeat( 12 ), 'error' ) );
			const boxes = await page.evaluate( () => [ '#verdict-banner', '#step', '#message', '#legend' ].map( ( s ) => {
				const el = document.querySelector( s );
				const r = el.getBoundingClientRect();
				return el.checkVisibility() && r.width > 0 ? { s, left: r.left, top: r.top, right: r.right, bottom: r.bottom } : null;
			} ).filter( Boolean ) );
			assert.equal( boxes.length, 4, `overlays shown: ${boxes.map( ( b ) => b.s )}` );
			for ( const a of boxes ) for ( const b of boxes ) {
				if ( a === b ) continue;
				const apart = a.right <= b.left || b.right <= a.left || a.bottom <= b.top || b.bottom <= a.top;
				assert.ok( apart, `${a.s} overlaps ${b.s}` );
			}
			await page.evaluate( () => window.weldpath.model.message( '' ) );
			assert.equal( await button( 'Export XML' ).isDisabled(), true );
			assert.match( await button( 'Export XML' ).getAttribute( 'title' ), /NO-GO/ );
			await page.waitForTimeout( 300 );
			await page.screenshot( { path: join( OUTPUT, `tablet-${orientation}-nogo.png` ) } );
			const fonts = await measureFonts( page );
			assert.ok( fonts.smallest.size >= 15 && fonts.verdictFigures >= 18, JSON.stringify( fonts ) );
			const axe = await runAxe( page );
			assert.deepEqual( axe.bad, [] );
			// Back to the sample job for what follows.
			await page.getByLabel( 'Job', { exact: true } ).setInputFiles( join( SAMPLE, 'job.json' ) );
			await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 5, null, { timeout: 30_000 } );
		} );

		if ( orientation !== 'landscape' ) return;

		test( 'Move point moves one point and ends; a tap on a marker selects and never moves', async () => {
			const page = app.page;
			await page.locator( '#points li' ).nth( 4 ).getByRole( 'button' ).click();
			const start = await clicks();
			await button( 'Move point' ).click();
			assert.equal( await button( 'Move point' ).getAttribute( 'aria-pressed' ), 'true' );
			// The first tap is on point 1's marker: it selects point 1, nothing moves.
			await tap( await page.evaluate( () => window.weldpath.screenOfPoint( 0 ) ) );
			await page.waitForFunction( () => window.weldpath.model.selected === 0 );
			assert.equal( await clicks(), start, 'a tap on a marker moves nothing' );
			assert.equal( await button( 'Move point' ).getAttribute( 'aria-pressed' ), 'true' );
			// Then the part: point 1 moves there, and the mode ends.
			await tap( await screenOfCad( [ - 30, 8, 13 ] ) );
			await page.waitForFunction( () => /^Point 1: -3\d\./.test( document.querySelectorAll( '#points li' )[ 0 ]?.innerText ?? '' ), null, { timeout: 30_000 } );
			assert.equal( await button( 'Move point' ).getAttribute( 'aria-pressed' ), 'false', 'Move point ended after one move' );
			const moved = await clicks();
			assert.notEqual( moved, start );
			assert.deepEqual( JSON.parse( moved ).slice( 1 ), JSON.parse( start ).slice( 1 ), 'only point 1 moved' );
			// A later tap on the part moves nothing.
			await tap( await screenOfCad( [ 10, 8, 13 ] ) );
			await page.waitForTimeout( 500 );
			assert.equal( await clicks(), moved );
			// Escape and a second press leave the mode.
			await button( 'Move point' ).click();
			await page.keyboard.press( 'Escape' );
			assert.equal( await button( 'Move point' ).getAttribute( 'aria-pressed' ), 'false' );
			await button( 'Add points' ).click();
			await button( 'Add points' ).click();
			assert.equal( await button( 'Add points' ).getAttribute( 'aria-pressed' ), 'false' );
			await button( 'Undo' ).click();
			await page.waitForFunction( ( s ) => JSON.stringify( window.weldpath.model.clicks ) === s, start );
		} );

		test( 'replacing the CAD model with points open asks first; no keeps the job, yes is one undo step', async () => {
			const page = app.page;
			const before = await page.evaluate( () => ( { cad: window.weldpath.model.cad.sha256, clicks: JSON.stringify( window.weldpath.model.clicks ) } ) );
			assert.equal( await page.evaluate( () => document.getElementById( 'cad-file' ).files[ 0 ]?.name ), 'tjoint.stl', 'the CAD input shows the loaded file' );
			let asked = null;
			page.once( 'dialog', ( d ) => {
				asked = d.message();
				d.dismiss();
			} );
			await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( OTHER_CAD );
			await page.locator( '#message' ).filter( { hasText: /tjoint-lean\.stl was not opened/ } ).waitFor( { timeout: 30_000 } );
			assert.match( asked, /^Open tjoint-lean\.stl as the CAD model\? The 5 weld points tapped on tjoint\.stl are cleared/ );
			assert.deepEqual( await page.evaluate( () => ( { cad: window.weldpath.model.cad.sha256, clicks: JSON.stringify( window.weldpath.model.clicks ) } ) ), before );
			assert.equal( await page.evaluate( () => document.getElementById( 'cad-file' ).files[ 0 ]?.name ), 'tjoint.stl' );

			page.once( 'dialog', ( d ) => d.accept() );
			await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( OTHER_CAD );
			await page.locator( '#cad-info' ).filter( { hasText: /tjoint-lean\.stl/ } ).waitFor( { timeout: 30_000 } );
			assert.equal( await page.locator( '#points li' ).count(), 0 );
			assert.equal( await page.evaluate( () => document.getElementById( 'cad-file' ).files[ 0 ]?.name ), 'tjoint-lean.stl' );
			await button( 'Undo' ).click();
			await page.locator( '#cad-info' ).filter( { hasText: /^tjoint\.stl/ } ).waitFor( { timeout: 30_000 } );
			await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 5, null, { timeout: 30_000 } );
			assert.deepEqual( await page.evaluate( () => ( { cad: window.weldpath.model.cad.sha256, clicks: JSON.stringify( window.weldpath.model.clicks ) } ) ), before );
			await button( 'Redo' ).click();
			await page.locator( '#cad-info' ).filter( { hasText: /tjoint-lean\.stl/ } ).waitFor( { timeout: 30_000 } );
			assert.equal( await page.locator( '#points li' ).count(), 0 );
			await button( 'Undo' ).click();
			await page.waitForFunction( () => document.querySelectorAll( '#points li' ).length === 5, null, { timeout: 30_000 } );
			// The same part in another format keeps the points without asking.
			page.once( 'dialog', ( d ) => assert.fail( `asked: ${d.message()}` ) );
			await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( join( SAMPLE, 'tjoint.glb' ) );
			await page.locator( '#cad-info' ).filter( { hasText: /tjoint\.glb/ } ).waitFor( { timeout: 30_000 } );
			assert.equal( await page.locator( '#points li' ).count(), 5 );
			page.removeAllListeners( 'dialog' );
		} );

		test( 'a text file named .stl is "not an STL file"; the error goes when a CAD model opens', async () => {
			const page = app.page;
			const before = await clicks();
			await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( { name: 'notes.stl', mimeType: 'model/stl', buffer: Buffer.from( 'Weld notes for the bracket: check the fillet on the +y side before welding, twice.\n' ) } );
			const alert = page.getByRole( 'alert' );
			await alert.filter( { hasText: /notes\.stl/ } ).waitFor( { timeout: 30_000 } );
			assert.match( await alert.innerText(), /^this is not an STL file: it starts with text that is neither 'solid' nor a binary header.* — notes\.stl$/ );
			assert.equal( await clicks(), before, 'the job stays' );
			assert.equal( await page.evaluate( () => document.getElementById( 'cad-file' ).files[ 0 ]?.name ), 'tjoint.glb', 'the input still shows the loaded model' );
			await page.getByLabel( 'CAD model', { exact: true } ).setInputFiles( join( SAMPLE, 'tjoint.stl' ) );
			await page.locator( '#cad-info' ).filter( { hasText: /^tjoint\.stl/ } ).waitFor( { timeout: 30_000 } );
			await page.waitForFunction( () => ! /not an STL file/.test( document.getElementById( 'message' ).textContent ) );
			assert.doesNotMatch( await page.locator( '#message' ).getAttribute( 'class' ), /error/ );
		} );
	} );
}

after( () => {
	writeFileSync( join( OUTPUT, 'figures-tablet.json' ), JSON.stringify( figures, null, 2 ) );
} );
