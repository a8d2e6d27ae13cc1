// Safe names for the files the page downloads. The stem comes from the user's CAD (or scan)
// file name, which can hold anything: a path, control or bidi characters, the characters
// Windows forbids, a leading dot (a hidden file), a reserved device name, or be very long.
// No imports: the e2e tests load this module on its own.

/** The longest stem kept, in characters (room is left for "-job.json"). */
export const MAX_STEM = 100;

// C0 and C1 controls, DEL, and the bidi/invisible formatting characters that can make a name
// read differently from what it is (U+202E turns "gpj.exe" into "exe.jpg").
const INVISIBLE = /[\u0000-\u001f\u007f-\u009f\u00ad\u061c\u180e\u200b-\u200f\u2028-\u202e\u2060-\u2069\ufeff\ufff9-\ufffb]/g;
// Reserved on Windows (and awkward everywhere): < > : " / \ | ? *
const RESERVED = /[<>:"/\\|?*]/g;
// Device names Windows refuses as a file name, with or without an extension.
const DEVICES = /^(con|prn|aux|nul|com[0-9¹²³]|lpt[0-9¹²³]|conin\$|conout\$)(\..*)?$/i;

/**
 * A file name stem safe to download under on any system, from a user's file name: its last
 * path part without the extension, with control, bidi and reserved characters removed or
 * replaced by "_", no leading or trailing dots or spaces, not a Windows device name, at most
 * MAX_STEM characters; `fallback` when nothing is left.
 */
export function safeStem( name, fallback = 'weldpath' ) {
	let base = String( name ?? '' ).normalize( 'NFC' ).split( /[\\/]/ ).pop();
	const dot = base.lastIndexOf( '.' );
	if ( dot > 0 ) base = base.slice( 0, dot );
	base = base.replace( /[\t\n\v\f\r]+/g, ' ' ).replace( INVISIBLE, '' ).replace( RESERVED, '_' ).replace( /\s+/g, ' ' );
	base = base.replace( /^[\s.]+|[\s.]+$/g, '' );
	if ( DEVICES.test( base ) ) base = `_${base}`;
	// Cut by code points, not UTF-16 units, so no surrogate pair is split.
	const chars = Array.from( base );
	if ( chars.length > MAX_STEM ) base = chars.slice( 0, MAX_STEM ).join( '' ).replace( /[\s.]+$/, '' );
	return base || fallback;
}
