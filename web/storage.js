// Autosave (the three.js editor's Storage): the open job is kept on this device in IndexedDB,
// database "weldpath", so that a reload, a closed tab or a crashed browser loses nothing.
//
//   store "files": "cad" {name, sha256, blob}, "scans" {sha256, items: [{name, blob}]} (a
//                  stripe image's item also {calibration: {name, blob}, pose: {name, blob}};
//                  a .gltf, CAD or scan, also beside: [{name, blob}], its buffers' files),
//                  "job" {name, blob} (the job file last opened), the loaded files themselves
//   store "state": "current", the model's toJSON() (clicks, pose, view, settings, history,
//                  a verdict summary, the verdict's result record: see Session.result) and
//                  which files it was made with
//
// The files are written when they change, the state on every change (200 ms after the last
// one, and at once when the page is hidden or closed). When the browser refuses storage
// (private mode, a blocked or broken database) or runs out of room, `status` says so and
// 'statusChanged' tells the page, which tells the user; the page goes on working either way.
// Nothing here leaves the device.

const DB_NAME = 'weldpath';
const DB_VERSION = 1;
const STATE_KEY = 'current';
const DEBOUNCE_MS = 200;

/** The files a .gltf was opened with, as kept: [{name, blob}]. */
function besideItems( beside ) {
	return beside.map( ( { name, blob } ) => ( { name, blob } ) );
}

/** A CAD file as kept or given back: {name, blob}, and for a .gltf the files beside it. */
function cadItem( { name, blob, beside } ) {
	return beside?.length ? { name, blob, beside: besideItems( beside ) } : { name, blob };
}

/** A scan patch as kept: {name, blob}, and for a stripe image its scanner calibration and
 * pose, {name, blob} each. */
function scanItem( { name, blob, calibration, pose, beside } ) {
	if ( beside?.length ) return { name, blob, beside: besideItems( beside ) };
	if ( ! calibration ) return { name, blob };
	return { name, blob, calibration: { name: calibration.name, blob: calibration.blob }, pose: { name: pose.name, blob: pose.blob } };
}

/** A request's or transaction's outcome as a promise. */
function done( request ) {
	return new Promise( ( resolve, reject ) => {
		request.onsuccess = () => resolve( request.result );
		request.onerror = () => reject( request.error );
	} );
}

function committed( tx ) {
	return new Promise( ( resolve, reject ) => {
		tx.oncomplete = () => resolve();
		tx.onabort = () => reject( tx.error ?? new DOMException( 'the transaction was aborted', 'AbortError' ) );
		tx.onerror = ( e ) => e.preventDefault?.();
	} );
}

function isQuota( error ) {
	return Boolean( error ) && ( error.name === 'QuotaExceededError' || /quota/i.test( error.message ?? '' ) );
}

export class JobStore extends EventTarget {
	constructor() {
		super();
		this.db = null;
		// 'off' (not opened yet), 'saved', 'refused' (no database), 'full' (a file did not fit;
		// `unsaved` names it), 'error' (a write failed otherwise; `error` says why)
		this.status = 'off';
		this.unsaved = [];
		this.error = null;
		this.persisted = null; // navigator.storage.persist()'s answer, when asked
	}

	setStatus( status, extra = {} ) {
		const changed = status !== this.status || extra.unsaved?.join( '\n' ) !== this.unsaved.join( '\n' );
		this.status = status;
		this.unsaved = extra.unsaved ?? [];
		this.error = extra.error ?? null;
		if ( changed ) this.dispatchEvent( new CustomEvent( 'statusChanged', { detail: this } ) );
	}

	/** Opens (or creates) the database. Resolves to whether storage is available. */
	async open() {
		try {
			if ( typeof indexedDB === 'undefined' || ! indexedDB ) throw new DOMException( 'IndexedDB is not available', 'SecurityError' );
			const request = indexedDB.open( DB_NAME, DB_VERSION );
			request.onupgradeneeded = () => {
				const db = request.result;
				if ( ! db.objectStoreNames.contains( 'files' ) ) db.createObjectStore( 'files' );
				if ( ! db.objectStoreNames.contains( 'state' ) ) db.createObjectStore( 'state' );
			};
			request.onblocked = () => {};
			this.db = await done( request );
			// Another tab upgrading the database: let it, and stop saving here.
			this.db.onversionchange = () => {
				this.db.close();
				this.db = null;
				this.setStatus( 'refused', { error: new Error( 'the database was closed by another tab' ) } );
			};
			this.setStatus( 'saved' );
			this.askToPersist();
			return true;
		} catch ( error ) {
			this.db = null;
			this.setStatus( 'refused', { error } );
			return false;
		}
	}

	/** The saved job: {state, cad: {blob, name} | null, scans: [{blob, name}], job} or null.
	 * A file is returned only if it is the one the state was made with (same sha256). */
	async load() {
		if ( ! this.db ) return null;
		const tx = this.db.transaction( [ 'files', 'state' ], 'readonly' );
		const files = tx.objectStore( 'files' );
		const [ state, cad, scans, job ] = await Promise.all( [
			done( tx.objectStore( 'state' ).get( STATE_KEY ) ),
			done( files.get( 'cad' ) ),
			done( files.get( 'scans' ) ),
			done( files.get( 'job' ) ),
		] );
		if ( ! state || state.weldpath_autosave !== 1 ) return null;
		const want = state.files ?? {};
		return {
			state,
			cad: want.cad && cad && cad.sha256 === want.cad.sha256 ? cadItem( cad ) : null,
			scans: want.scan && scans && scans.sha256 === want.scan.sha256 ? scans.items.map( scanItem ) : [],
			job: job ? { blob: job.blob, name: job.name } : null,
		};
	}

	/** Writes one file record ('cad', 'scans' or 'job'; null deletes it). Resolves to whether it
	 * was stored; a full disk or quota makes it false and sets the status. */
	async putFile( key, record, label ) {
		if ( ! this.db ) return false;
		try {
			const tx = this.db.transaction( 'files', 'readwrite' );
			if ( record ) tx.objectStore( 'files' ).put( record, key );
			else tx.objectStore( 'files' ).delete( key );
			await committed( tx );
			this.unsaved = this.unsaved.filter( ( u ) => u.key !== key );
			if ( this.status !== 'saved' && this.unsaved.length === 0 ) this.setStatus( 'saved' );
			if ( record ) this.askToPersist();
			return true;
		} catch ( error ) {
			// The old record must not stand for the new file.
			await this.deleteQuietly( key );
			if ( isQuota( error ) ) {
				const unsaved = [ ...this.unsaved.filter( ( u ) => u.key !== key ), { key, ...label } ];
				this.setStatus( 'full', { unsaved } );
			} else {
				this.setStatus( 'error', { error, unsaved: this.unsaved } );
			}
			return false;
		}
	}

	async deleteQuietly( key ) {
		try {
			const tx = this.db.transaction( 'files', 'readwrite' );
			tx.objectStore( 'files' ).delete( key );
			await committed( tx );
		} catch {
			// Nothing more can be done: load() checks the sha256 anyway.
		}
	}

	/** Writes the state record. `flush` commits at once (the page is going away). */
	async putState( state, { flush = false } = {} ) {
		if ( ! this.db ) return false;
		try {
			const tx = this.db.transaction( 'state', 'readwrite', { durability: 'strict' } );
			tx.objectStore( 'state' ).put( { weldpath_autosave: 1, savedAt: Date.now(), ...state }, STATE_KEY );
			if ( flush && tx.commit ) tx.commit();
			await committed( tx );
			if ( this.status === 'error' ) this.setStatus( this.unsaved.length ? 'full' : 'saved', { unsaved: this.unsaved } );
			return true;
		} catch ( error ) {
			if ( isQuota( error ) ) this.setStatus( 'full', { unsaved: [ ...this.unsaved, { key: 'state' } ] } );
			else this.setStatus( 'error', { error, unsaved: this.unsaved } );
			return false;
		}
	}

	/** Forgets the saved job (a new job). */
	async clear() {
		if ( ! this.db ) return;
		const tx = this.db.transaction( [ 'files', 'state' ], 'readwrite' );
		tx.objectStore( 'files' ).clear();
		tx.objectStore( 'state' ).clear();
		await committed( tx );
		this.setStatus( 'saved' );
	}

	/** Asks once that the browser keep the data under storage pressure; its answer is shown. */
	askToPersist() {
		if ( this.persisted !== null || ! navigator.storage?.persist ) return;
		this.persisted = 'asking';
		navigator.storage.persist().then( ( granted ) => {
			this.persisted = granted;
			this.dispatchEvent( new CustomEvent( 'statusChanged', { detail: this } ) );
		}, () => {
			this.persisted = false;
		} );
	}
}

/**
 * Saves the model's job into a JobStore on every change: the files when they change, the
 * state debounced. `snapshot()` gives the state record; `files()` gives {cad: {name, sha256,
 * blob}, scans: {sha256, items: [{name, blob}]}, job: {name, blob}} (any of them null).
 * Paused while a saved job is being restored.
 */
export class Autosave {
	constructor( model, store, { snapshot, files } ) {
		this.model = model;
		this.store = store;
		this.snapshot = snapshot;
		this.files = files;
		this.paused = true;
		this.timer = null;
		this.saves = 0; // state records written (tests wait on it)
		// What the store holds (a sha256, or the job's blob), and what failed to fit (not
		// retried until the file changes).
		this.stored = { cad: null, scans: null, job: null };
		this.failed = { cad: null, scans: null, job: null };
		this.writing = Promise.resolve();
		const s = model.signals;
		for ( const name of [ 'clicksChanged', 'selectionChanged', 'poseChanged', 'viewChanged', 'configChanged', 'verdictChanged', 'resultChanged', 'historyChanged', 'cadChanged', 'scanChanged' ] ) {
			s[ name ].add( () => this.schedule() );
		}
		const flush = () => this.flush();
		addEventListener( 'pagehide', flush );
		document.addEventListener( 'visibilitychange', () => {
			if ( document.visibilityState === 'hidden' ) flush();
		} );
	}

	/** What the store holds already (after a restore), so the same files are not written again. */
	knowStored( { cad = null, scans = null, job = null } ) {
		this.stored = { cad: cad?.sha256 ?? null, scans: scans?.sha256 ?? null, job: job?.blob ?? null };
	}

	/** Forgets what the store holds (it was cleared). */
	forget() {
		this.stored = { cad: null, scans: null, job: null };
		this.failed = { cad: null, scans: null, job: null };
	}

	resume() {
		this.paused = false;
		this.schedule();
	}

	pause() {
		this.paused = true;
		clearTimeout( this.timer );
		this.timer = null;
	}

	/** Writes what is due at once, waits for every write, and saves nothing more: this tab
	 * gives the job to another (tabs.js). */
	async settle() {
		const due = this.timer !== null;
		this.pause();
		if ( due && this.store.db ) this.save();
		await this.writing;
	}

	schedule() {
		if ( this.paused || ! this.store.db ) return;
		clearTimeout( this.timer );
		this.timer = setTimeout( () => this.save(), DEBOUNCE_MS );
	}

	/** Resolves once every change so far is written. */
	async idle() {
		while ( this.timer !== null ) await new Promise( ( resolve ) => setTimeout( resolve, 50 ) );
		await this.writing;
	}

	/** Saves the state at once if a save is due (the page is hidden or going away): the
	 * transaction starts now, not after the writes queued before it. */
	flush() {
		if ( this.timer === null || this.paused || ! this.store.db ) return;
		clearTimeout( this.timer );
		this.timer = null;
		const files = this.files();
		const state = this.withFiles( this.snapshot(), files );
		this.store.putState( state, { flush: true } ).then( ( ok ) => ok && this.saves ++ );
		// Files that changed in the last moment still get their turn if the page lives on.
		this.writing = this.writing.then( () => this.write( this.snapshot(), this.files() ) );
	}

	/** Writes what changed: the files first (so the state never names files that are not
	 * there), then the state. Writes are queued one after the other. */
	save() {
		this.timer = null;
		const state = this.snapshot();
		const files = this.files();
		this.writing = this.writing.then( () => this.write( state, files ) );
		return this.writing;
	}

	/** The state record with its `files` (a snapshot's `keepFiles` stands instead when given). */
	withFiles( state, files ) {
		const { keepFiles, ...rest } = state;
		return { ...rest, files: keepFiles ?? this.describe( files ) };
	}

	/** The state's record of its files: names, sha256 and whether the store holds them. */
	describe( files ) {
		return {
			cad: files.cad ? { name: files.cad.name, sha256: files.cad.sha256, stored: this.stored.cad === files.cad.sha256 } : null,
			scan: files.scans ? { names: files.scans.items.map( ( i ) => i.name ), sha256: files.scans.sha256, stored: this.stored.scans === files.scans.sha256 } : null,
		};
	}

	async write( state, files ) {
		const store = this.store;
		if ( ! store.db ) return;
		const sync = async ( key, id, record, label ) => {
			if ( id === this.stored[ key ] || ( id !== null && id === this.failed[ key ] ) ) return;
			const ok = await store.putFile( key, record, label );
			this.stored[ key ] = ok ? id : undefined;
			this.failed[ key ] = ok ? null : id;
		};
		const { cad, scans, job } = files;
		await sync( 'cad', cad?.sha256 ?? null, cad && { sha256: cad.sha256, ...cadItem( cad ) },
			cad && { name: cad.name, bytes: cad.blob.size + ( cad.beside ?? [] ).reduce( ( n, b ) => n + b.blob.size, 0 ) } );
		await sync( 'scans', scans?.id ?? scans?.sha256 ?? null, scans && { sha256: scans.sha256, items: scans.items.map( scanItem ) },
			scans && { name: scans.items.map( ( i ) => i.name ).join( ', ' ), bytes: scans.items.reduce( ( n, i ) => n + i.blob.size, 0 ) } );
		await sync( 'job', job?.blob ?? null, job && { name: job.name, blob: job.blob }, job && { name: job.name, bytes: job.blob.size } );
		if ( await store.putState( this.withFiles( state, files ) ) ) this.saves ++;
	}
}
