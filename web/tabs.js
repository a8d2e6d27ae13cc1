// One job, one editing tab. The job saved on this device (storage.js) is one record: two tabs
// saving it in turn would each overwrite the other's edits. So one tab at a time holds the
// Web Lock "weldpath-job" and edits; a tab that opens while another holds it opens the saved
// job read-only (it saves nothing and refuses edits) and says so. "Take over" asks the editing
// tab, over the BroadcastChannel "weldpath-job", to save everything and let go; that tab turns
// read-only, the lock passes, and the new tab reloads the job with every edit of the other.
//
//   messages: {type: 'reader'}        a tab opened read-only (the editor tells its user)
//             {type: 'release'}       a reader asks the editor to save and let go
//             {type: 'released'}      the editor has saved everything and let go
//
// An editor that does not answer within RELEASE_WAIT_MS (a frozen tab) has its lock taken
// anyway (`steal`); it then turns read-only, and what it had not saved yet is its own to lose.
// Without Web Locks (a page not in a secure context) every tab edits, as before.

const LOCK = 'weldpath-job';
const CHANNEL = 'weldpath-job';
const RELEASE_WAIT_MS = 5000;
/** sessionStorage key: this tab reloads to take over (its next start steals the lock). */
const TAKE_OVER = 'weldpath-take-over';

export class TabGuard extends EventTarget {
	constructor() {
		super();
		this.role = 'editor'; // 'editor' | 'reader'
		this.release = null; // lets the lock go
		this.onRelease = null; // set by the page: saves everything (a promise), before the lock goes
		this.channel = typeof BroadcastChannel === 'function' ? new BroadcastChannel( CHANNEL ) : null;
		if ( this.channel ) this.channel.onmessage = ( e ) => this.received( e.data );
	}

	get available() {
		return Boolean( navigator.locks?.request );
	}

	/** Takes the lock if it is free (or, after "Take over", in any case). Resolves to the role. */
	async start() {
		if ( ! this.available ) return this.role;
		const stealing = sessionStorage.getItem( TAKE_OVER ) === '1';
		sessionStorage.removeItem( TAKE_OVER );
		const held = await this.acquire( stealing ? { steal: true } : { ifAvailable: true } );
		this.setRole( held ? 'editor' : 'reader' );
		if ( ! held ) this.post( { type: 'reader' } );
		return this.role;
	}

	/** Requests the lock; resolves to whether it is held (kept until release() or the tab goes). */
	acquire( options ) {
		return new Promise( ( resolve ) => {
			navigator.locks.request( LOCK, options, ( lock ) => {
				if ( ! lock ) {
					resolve( false );
					return undefined;
				}
				resolve( true );
				return new Promise( ( release ) => {
					this.release = release;
				} );
			} ).catch( () => {
				// The lock was taken from this tab (steal): it edits no more.
				this.release = null;
				if ( this.role === 'editor' ) this.setRole( 'reader', { released: true } );
			} );
		} );
	}

	setRole( role, detail = {} ) {
		this.role = role;
		this.dispatchEvent( new CustomEvent( 'roleChanged', { detail: { role, ...detail } } ) );
	}

	post( message ) {
		this.channel?.postMessage( message );
	}

	async received( message ) {
		if ( message?.type === 'reader' && this.role === 'editor' ) {
			this.dispatchEvent( new CustomEvent( 'readerOpened' ) );
		} else if ( message?.type === 'release' && this.role === 'editor' && this.release ) {
			// Read-only first (no edit after this point), then everything saved, then let go.
			this.setRole( 'reader', { released: true } );
			try {
				await this.onRelease?.();
			} finally {
				const release = this.release;
				this.release = null;
				release?.();
				this.post( { type: 'released' } );
			}
		} else if ( message?.type === 'released' ) {
			this.dispatchEvent( new CustomEvent( 'released' ) );
		}
	}

	/** "Take over": the editing tab saves and lets go (or is waited for RELEASE_WAIT_MS), then
	 * this tab reloads as the editor, with the job as saved. */
	async takeOver() {
		const released = new Promise( ( resolve ) => {
			this.addEventListener( 'released', resolve, { once: true } );
			setTimeout( resolve, RELEASE_WAIT_MS );
		} );
		this.post( { type: 'release' } );
		// No tab holds the job (the editing one was closed): nothing to wait for.
		const { held = [] } = await navigator.locks.query().catch( () => ( {} ) );
		if ( held.some( ( lock ) => lock.name === LOCK ) ) await released;
		sessionStorage.setItem( TAKE_OVER, '1' );
		location.reload();
	}
}
