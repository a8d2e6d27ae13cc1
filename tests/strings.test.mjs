// web/strings.js is the one source of the page's text (no browser needed: the module has no
// imports): every key in it is read (Strings.key in web/*.js, or data-string="key" and its
// attribute variants in static/index.html), every key read is in it, and index.html writes no
// text of its own.

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, readdirSync } from 'node:fs';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { Strings, STRING_ATTRIBUTES } from '../web/strings.js';

const ROOT = join( dirname( fileURLToPath( import.meta.url ) ), '..' );
const WEB = join( ROOT, 'web' );
/** The page without its comments (they may name the markup). */
const HTML = readFileSync( join( ROOT, 'static', 'index.html' ), 'utf8' ).replace( /<!--[\s\S]*?-->/g, '' );

/** The modules that read Strings, by name (strings.js itself defines them). */
const modules = readdirSync( WEB ).filter( ( f ) => f.endsWith( '.js' ) && f !== 'strings.js' )
	.map( ( f ) => ( { file: `web/${f}`, text: readFileSync( join( WEB, f ), 'utf8' ) } ) );

/** Keys read by the modules: [file, key] for each Strings.key. */
const readInJs = modules.flatMap( ( { file, text } ) => [ ...text.matchAll( /\bStrings\.(\w+)/g ) ].map( ( m ) => [ file, m[ 1 ] ] ) );

/** Keys named by index.html: [attribute, key] for each data-string or data-string-NAME. */
const readInHtml = [ ...HTML.matchAll( /\s(data-string(?:-[\w-]+)?)="([^"]*)"/g ) ].map( ( m ) => [ m[ 1 ], m[ 2 ] ] );

test( 'every key of strings.js is read by a module or the page', () => {
	const read = new Set( [ ...readInJs, ...readInHtml ].map( ( [ , key ] ) => key ) );
	const unread = Object.keys( Strings ).filter( ( key ) => ! read.has( key ) );
	assert.deepEqual( unread, [], 'keys nobody reads' );
} );

test( 'every key the modules read is in strings.js, by name', () => {
	const missing = readInJs.filter( ( [ , key ] ) => ! Object.hasOwn( Strings, key ) ).map( ( [ file, key ] ) => `${file}: Strings.${key}` );
	assert.deepEqual( missing, [], 'keys strings.js lacks' );
	// A key looked up by a computed name would escape both checks.
	const computed = modules.filter( ( { text } ) => /\bStrings\s*\[/.test( text ) ).map( ( { file } ) => file );
	assert.deepEqual( computed, [], 'Strings[...] lookups' );
} );

test( 'every key the page names is a text in strings.js, for an attribute applyStrings fills', () => {
	assert.ok( readInHtml.length > 40, `${readInHtml.length} labels in index.html` );
	const known = new Set( [ 'data-string', ...STRING_ATTRIBUTES.map( ( a ) => `data-string-${a}` ) ] );
	const bad = readInHtml.filter( ( [ attribute, key ] ) => ! known.has( attribute ) || typeof Strings[ key ] !== 'string' || ! Object.hasOwn( Strings, key ) )
		.map( ( [ attribute, key ] ) => `${attribute}="${key}"` );
	assert.deepEqual( bad, [], 'labels with no text in strings.js (or an attribute applyStrings does not fill)' );
} );

test( 'index.html writes no text of its own', () => {
	// An element filled by data-string is empty in the page.
	const filled = [ ...HTML.matchAll( /<(\w+)\b[^>]*\sdata-string="[^"]*"[^>]*>([^<]*)</g ) ].filter( ( m ) => m[ 2 ] !== '' ).map( ( m ) => m[ 0 ] );
	assert.deepEqual( filled, [], 'text beside a data-string key' );
	// No text between tags in the body but unit symbols and the legend's 0.
	const body = /<body>([\s\S]*)<\/body>/.exec( HTML )[ 1 ];
	const texts = [ ...body.matchAll( />([^<]+)</g ) ].map( ( m ) => m[ 1 ].trim() ).filter( Boolean );
	assert.deepEqual( texts.filter( ( t ) => ! [ 'mm', 'm', 'in', '0' ].includes( t ) ), [], 'text written in index.html' );
	// No label written as an attribute (alt="" marks a decorative image).
	const attributes = [ ...HTML.matchAll( new RegExp( `\\s(${STRING_ATTRIBUTES.join( '|' )})="([^"]+)"`, 'g' ) ) ].map( ( m ) => m[ 0 ].trim() );
	assert.deepEqual( attributes, [], 'labels written as attributes in index.html' );
	assert.match( HTML, /<title data-string="\w+"><\/title>/ );
} );
