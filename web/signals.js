// Named signals (the three.js editor's signals, minus the library): panels subscribe to the
// model's signals and never call each other.

export class Signal {
	constructor() {
		this.listeners = new Set();
	}

	add( listener ) {
		this.listeners.add( listener );
		return () => this.listeners.delete( listener );
	}

	dispatch( ...args ) {
		for ( const listener of [ ...this.listeners ] ) listener( ...args );
	}
}

export function createSignals( names ) {
	const signals = {};
	for ( const name of names ) signals[ name ] = new Signal();
	return signals;
}
