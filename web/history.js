// Undo / redo: every edit is a command run through History.execute (the three.js editor's
// History). Consecutive updatable commands of one type (a gizmo drag) merge into one step.

const MERGE_MS = 500;

export class History {
	constructor( model ) {
		this.model = model;
		this.undos = [];
		this.redos = [];
		this.lastTime = 0;
		this.acting = null; // 'undo' | 'redo' while one runs (the verdict panel says so)
	}

	/** Edits are refused while the page is read-only (another tab edits the job). */
	refused() {
		if ( ! this.model.readOnly ) return false;
		this.model.refusedEdit?.();
		return true;
	}

	/** An edit already made (a file replaced after it was read): kept as one undo step without
	 * running it again. */
	record( command ) {
		if ( this.refused() ) return;
		this.undos.push( command );
		this.lastTime = 0;
		this.redos = [];
		this.model.signals.historyChanged.dispatch();
	}

	execute( command ) {
		if ( this.refused() ) return;
		const last = this.undos[ this.undos.length - 1 ];
		const now = performance.now();
		const merge = last && command.updatable && last.updatable && last.type === command.type &&
			last.target === command.target && now - this.lastTime < MERGE_MS;
		if ( merge ) {
			last.update( command );
			last.execute();
		} else {
			command.execute();
			this.undos.push( command );
		}
		this.lastTime = now;
		this.redos = [];
		this.model.signals.historyChanged.dispatch();
	}

	undo() {
		if ( this.refused() ) return;
		const command = this.undos.pop();
		if ( ! command ) return;
		this.acting = 'undo';
		try {
			command.undo();
		} finally {
			this.acting = null;
		}
		this.redos.push( command );
		this.lastTime = 0;
		this.model.signals.historyChanged.dispatch();
	}

	redo() {
		if ( this.refused() ) return;
		const command = this.redos.pop();
		if ( ! command ) return;
		this.acting = 'redo';
		try {
			command.execute();
		} finally {
			this.acting = null;
		}
		this.undos.push( command );
		this.lastTime = 0;
		this.model.signals.historyChanged.dispatch();
	}

	canUndo() {
		return this.undos.length > 0;
	}

	canRedo() {
		return this.redos.length > 0;
	}

	clear() {
		this.undos = [];
		this.redos = [];
		this.model.signals.historyChanged.dispatch();
	}

	/** The steps from toJSON(); `make(json)` builds a command (commandFromJSON). A step that
	 * cannot be rebuilt drops the history rather than the job. */
	fromJSON( json, make ) {
		try {
			this.undos = ( json?.undos ?? [] ).map( make );
			this.redos = ( json?.redos ?? [] ).map( make );
		} catch {
			this.undos = [];
			this.redos = [];
		}
		this.lastTime = 0;
		this.model.signals.historyChanged.dispatch();
	}

	/** The steps to keep with the job. A transient step (a replaced file, whose files are not
	 * kept) cuts each stack: only the steps between it and now are kept, so that no kept step
	 * refers to a file the reloaded job does not have. */
	toJSON() {
		const kept = ( stack ) => {
			const cut = stack.findLastIndex( ( c ) => c.transient );
			return stack.slice( cut + 1 ).map( ( c ) => c.toJSON() );
		};
		return { undos: kept( this.undos ), redos: kept( this.redos ) };
	}
}
