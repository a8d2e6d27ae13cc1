// The stripe image panel (the paper's Fig. 3, middle and right): a stripe image of the
// structured-light scanner beside the 3D view, with the stripes the core detected drawn over
// it, coloured by their index, the reference stripe in orange and unindexed segments dashed
// grey, and the index written on each long segment. It draws what the core reported
// (Session.addStripeScan's `detection`, pixel coordinates); it computes nothing itself.
// An <img> and an SVG overlay: the page keeps one canvas (the 3D view).

import { Strings } from './strings.js';

const SVG = 'http://www.w3.org/2000/svg';
const NONE = - 2147483648;
/** Segments shorter than this (centres) carry no number. */
const LABEL_MIN_POINTS = 60;
/** One number per cell of this size (image pixels), so that the numbers do not pile up. */
const LABEL_CELL = [ 72, 20 ];

const $ = ( id ) => document.getElementById( id );

function colour( stripe ) {
	return `hsl(${( stripe * 47 ) % 360 + ( stripe < 0 ? 360 : 0 )}, 85%, 62%)`;
}

export class StripePanel {
	/** @param {import('./model.js').Model} model */
	constructor( model ) {
		this.model = model;
		this.open = false;
		this.url = null;
		this.shown = null; // the name of the image shown
		$( 'show-stripes' ).addEventListener( 'click', () => this.toggle( ! this.open ) );
		$( 'stripe-select' ).addEventListener( 'change', ( e ) => this.show( e.target.value ) );
		model.signals.scanChanged.add( () => this.scanChanged() );
		this.scanChanged();
	}

	detections() {
		return this.model.scan?.detections ?? [];
	}

	scanChanged() {
		const list = this.detections();
		$( 'show-stripes' ).disabled = list.length === 0;
		if ( list.length === 0 ) $( 'show-stripes' ).title = Strings.whyNoStripes;
		else $( 'show-stripes' ).removeAttribute( 'title' );
		const select = $( 'stripe-select' );
		select.replaceChildren( ...list.map( ( d ) => new Option( d.name, d.name ) ) );
		select.hidden = list.length < 2;
		if ( list.length === 0 ) {
			this.toggle( false );
			this.forgetImage();
			return;
		}
		// A new scan: its first image (or the one shown, if it is still there).
		const keep = list.find( ( d ) => d.name === this.shown );
		this.shown = null;
		if ( this.open ) this.show( keep ? keep.name : list[ 0 ].name );
	}

	toggle( open ) {
		this.open = open && this.detections().length > 0;
		$( 'show-stripes' ).setAttribute( 'aria-pressed', String( this.open ) );
		$( 'stripe-panel' ).hidden = ! this.open;
		if ( this.open ) this.show( this.shown ?? this.detections()[ 0 ].name );
	}

	/** Shows the stripe image `name` with its detection. */
	show( name ) {
		const d = this.detections().find( ( x ) => x.name === name );
		const source = this.model.scan?.sources?.find( ( s ) => s.name === name && s.calibration );
		if ( ! d || ! source ) return;
		if ( this.shown === name && this.url ) return;
		this.forgetImage();
		this.shown = name;
		$( 'stripe-select' ).value = name;
		this.url = URL.createObjectURL( source.blob );
		const img = $( 'stripe-image' );
		img.alt = Strings.stripeImageAlt( name );
		img.src = this.url;
		$( 'stripe-caption' ).textContent = Strings.stripeCaption( d );
		this.draw( d );
	}

	/** Lets go of the image shown (its object URL holds the file's bytes). */
	forgetImage() {
		if ( this.url ) URL.revokeObjectURL( this.url );
		this.url = null;
		this.shown = null;
		$( 'stripe-image' ).removeAttribute( 'src' );
		$( 'stripe-overlay' ).replaceChildren();
	}

	/** The detection as SVG: one polyline per segment, numbers on the long ones. */
	draw( d ) {
		const svg = $( 'stripe-overlay' );
		svg.setAttribute( 'viewBox', `0 0 ${d.width} ${d.height}` );
		const lines = document.createElementNS( SVG, 'g' );
		lines.setAttribute( 'class', 'stripe-lines' );
		const labels = document.createElementNS( SVG, 'g' );
		labels.setAttribute( 'class', 'stripe-labels' );
		const taken = new Set();
		const segments = d.stripes.length;
		for ( let s = 0; s < segments; s ++ ) {
			const start = d.offsets[ s ];
			const end = d.offsets[ s + 1 ];
			if ( end - start < 2 ) continue;
			const stripe = d.stripes[ s ];
			const reference = d.reference[ s ] === 1;
			let points = '';
			for ( let i = start; i < end; i ++ ) points += `${d.points[ 2 * i ].toFixed( 1 )},${d.points[ 2 * i + 1 ].toFixed( 1 )} `;
			const line = document.createElementNS( SVG, 'polyline' );
			line.setAttribute( 'points', points );
			if ( stripe === NONE ) line.setAttribute( 'class', 'unindexed' );
			else if ( reference ) line.setAttribute( 'class', 'reference' );
			else line.setAttribute( 'stroke', colour( stripe ) );
			line.dataset.stripe = stripe === NONE ? '' : String( stripe );
			lines.append( line );
			if ( stripe === NONE || end - start < LABEL_MIN_POINTS ) continue;
			const mid = start + ( ( end - start ) >> 1 );
			const x = d.points[ 2 * mid ];
			const y = d.points[ 2 * mid + 1 ];
			const cell = `${Math.floor( x / LABEL_CELL[ 0 ] )},${Math.floor( y / LABEL_CELL[ 1 ] )}`;
			if ( taken.has( cell ) && ! reference ) continue;
			taken.add( cell );
			const text = document.createElementNS( SVG, 'text' );
			text.setAttribute( 'x', x.toFixed( 1 ) );
			text.setAttribute( 'y', ( y - 3 ).toFixed( 1 ) );
			if ( reference ) text.setAttribute( 'class', 'reference' );
			else text.setAttribute( 'fill', colour( stripe ) );
			text.textContent = String( stripe );
			labels.append( text );
		}
		svg.replaceChildren( lines, labels );
	}
}
