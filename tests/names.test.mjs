// The download names: web/names.js's safeStem on hostile file names (no browser needed: the
// module has no imports).

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { safeStem, MAX_STEM } from '../web/names.js';

test( 'ordinary names keep their stem', () => {
	assert.equal( safeStem( 'tjoint.stl' ), 'tjoint' );
	assert.equal( safeStem( 'Bracket rev B.step.glb' ), 'Bracket rev B.step' );
	assert.equal( safeStem( 'Schweißnaht Ø12.obj' ), 'Schweißnaht Ø12' );
	assert.equal( safeStem( 'scan.ply + patch2.ply' ), 'scan.ply + patch2' );
} );

test( 'hostile names become safe names', () => {
	const cases = [
		[ '../../etc/passwd.stl', 'passwd' ],
		[ '..\\..\\Windows\\System32\\evil.stl', 'evil' ],
		[ 'C:\\parts\\bracket.stl', 'bracket' ],
		[ 'a<b>c:d"e|f?g*h.stl', 'a_b_c_d_e_f_g_h' ],
		[ 'line\nbreak\u0000nul\u001b[31m.stl', 'line breaknul[31m' ],
		[ '\u202egpj.exe', 'gpj' ],
		[ 'invoice\u202Efdp.stl', 'invoicefdp' ],
		[ 'zero\u200bwidth\ufeff.stl', 'zerowidth' ],
		[ '.bashrc', 'bashrc' ],
		[ '...hidden.stl', 'hidden' ],
		[ '  spaced  out  .stl', 'spaced out' ],
		[ 'trailing dots....stl', 'trailing dots' ],
		[ 'CON.stl', '_CON' ],
		[ 'nul', '_nul' ],
		[ 'com1.part.stl', '_com1.part' ],
		[ 'LPT9', '_LPT9' ],
		[ 'console.stl', 'console' ],
	];
	for ( const [ name, want ] of cases ) assert.equal( safeStem( name ), want, JSON.stringify( name ) );
} );

test( 'nothing usable falls back to "weldpath"', () => {
	for ( const name of [ '', '.', '..', '...', '/', '\\', '.stl', '\u0000\u0001', '\u202e', '   ', null, undefined ] ) {
		const stem = safeStem( name );
		assert.ok( stem === 'weldpath' || stem === 'stl', `${JSON.stringify( name )} gave ${JSON.stringify( stem )}` );
	}
	assert.equal( safeStem( '' ), 'weldpath' );
	assert.equal( safeStem( '....' ), 'weldpath' );
	assert.equal( safeStem( '\u0000\u0001' ), 'weldpath' );
} );

test( 'long names are cut, by characters, not halfway through one', () => {
	const long = `${'x'.repeat( 300 )}.stl`;
	assert.equal( safeStem( long ).length, MAX_STEM );
	const emoji = `${'🔩'.repeat( 150 )}.stl`;
	const stem = safeStem( emoji );
	assert.equal( Array.from( stem ).length, MAX_STEM );
	assert.equal( stem, '🔩'.repeat( MAX_STEM ) );
	assert.equal( safeStem( `${'a'.repeat( 99 )}. b.stl` ), 'a'.repeat( 99 ), 'no trailing dot after the cut' );
} );

test( 'every result is a plain file name', () => {
	const bad = /[<>:"/\\|?*\u0000-\u001f\u007f\u202a-\u202e\u2066-\u2069]|^[.\s]|[.\s]$/;
	const names = [ '../a.stl', 'a/b\\c.stl', ' .x. ', '\u202e\u202d.stl', 'a'.repeat( 500 ), '<script>.stl', 'prn.txt', '😀/../😀.glb' ];
	for ( const name of names ) {
		const stem = safeStem( name );
		assert.doesNotMatch( stem, bad, `${JSON.stringify( name )} gave ${JSON.stringify( stem )}` );
		assert.ok( stem.length > 0 && Array.from( stem ).length <= MAX_STEM );
	}
} );
