// Every user-facing text of the page, in one place (the three.js editor's Strings).
// Button and input names are part of the page's contract (tests find controls by them).
// The page's own labels (index.html) name their key and are filled from here at startup by
// applyStrings: data-string="key" is an element's text, data-string-aria-label="key" (and
// -title, -placeholder, -alt) an attribute. tests/strings.test.mjs checks that every key is
// read somewhere and that every key read is here.

const en = {
	appName: 'weldpath',
	toolsLabel: 'Tools',
	viewportLabel: '3D view: drag to orbit, two fingers to pan and zoom; with Add points on, tap the part to add a weld point. Keys: A add points, M move point, V compute visibility, R register, F fit view, Esc leave a mode',

	// file inputs (accessible names)
	cadInput: 'CAD model',
	scanInput: 'Scan',
	jobInput: 'Job',
	cadUnits: 'CAD units',
	scanUnits: 'Point cloud units',
	filesHeading: 'Files',
	dropHint: 'Files stay on this device. Drop files anywhere on the page.',
	dropZone: 'Drop CAD model, scan (or stripe image with its calibration and pose) or job files',
	noCad: 'no CAD model (taps go on the scan: online mode)',
	noScan: 'no scan',
	cadInfo: ( c ) => `${c.name}: ${c.triangles.toLocaleString()} triangles` + ( c.faces ? `, ${c.faces.toLocaleString()} CAD faces${c.fileUnit ? `, file in ${c.fileUnit}, read in mm` : ', read in mm'}` : '' ),
	scanInfo: ( s ) => `${s.name}: ${s.points.toLocaleString()} points${s.patches > 1 ? ` from ${s.patches} patches` : ''}`,

	// toolbar (accessible names)
	addPoints: 'Add points',
	computeVisibility: 'Compute visibility',
	register: 'Register',
	exportXml: 'Export XML',
	exportRapid: 'Export RAPID',
	saveJob: 'Save job',
	undo: 'Undo',
	redo: 'Redo',
	fitView: 'Fit view',
	scannerView: 'Scanner view',
	movePart: 'Move part',
	rotatePart: 'Rotate part',
	cancel: 'Cancel',
	movePoint: 'Move point',
	showBefore: 'Show before',
	showStripes: 'Show stripe image',

	// file reading
	reading: ( name, done, total ) => `Reading ${name}: ${( done / 1e6 ).toFixed( 1 )} of ${( total / 1e6 ).toFixed( 1 )} MB`,
	parsing: ( name, mb ) => `Reading ${name} (${mb.toFixed( 1 )} MB): parsing and indexing…`,
	retapHint: ( i ) => `Tap the part where point ${i + 1} should go (or tap another point to pick that one).`,
	selectFirst: 'Tap a point (or pick it in the list) to choose which one to move, then tap its new place.',
	pointMoved: ( i ) => `Point ${i + 1} moved. Move point is off again.`,
	pointSelected: ( i ) => `Point ${i + 1} selected.`,

	// points
	pointsHeading: 'Weld points',
	noPoints: 'No points yet: turn on "Add points" and tap the weld seam on the part.',
	point: ( i, p ) => `Point ${i + 1}: ${p.map( ( v ) => v.toFixed( 1 ) ).join( ', ' )}`,
	deletePoint: 'Delete point',
	pointUp: 'Move point earlier',
	pointDown: 'Move point later',
	clearPoints: 'Clear points',

	// pose
	poseHeading: 'Part placement (before registration)',
	poseFields: [ 'x (mm)', 'y (mm)', 'z (mm)', 'rx (deg)', 'ry (deg)', 'rz (deg)' ],
	poseField: ( f ) => `Placement ${f}`,
	applyPose: 'Apply placement',
	resetPose: 'Reset placement',

	// checks
	checksHeading: 'Checks',
	globalLimit: 'Global RMSE limit (mm)',
	localLimit: 'Local RMSE limit (mm)',
	overlapLimit: 'Minimum overlap (%)',

	// verdict panel (role=status)
	verdictHeading: 'Verdict',
	noVerdict: 'No verdict yet: compute visibility, then register the part to the scan.',
	go: 'GO',
	noGo: 'NO-GO',
	goSentence: 'the path is verified against the scan; export it.',
	noGoSentence: 'the path was not verified:',
	onlineSentence: 'online mode: the path was picked on the scan itself.',
	// a result kept with the job (storage.js) and what clears it
	verdictRestored: 'Restored from this device with the job: the same files, settings, points and placement, so the export is the one made then.',
	resultCleared: ( c ) => `The verdict was cleared because ${{
		points: 'the points changed',
		placement: 'the part\'s placement changed',
		cad: 'the CAD model was replaced',
		scan: 'the scan was replaced',
		settings: 'the settings changed',
		visibility: 'visibility was computed again',
	}[ c.what ] ?? 'the job changed'}${{ undo: ' (undo)', redo: ' (redo)' }[ c.by ] ?? ''}. Register again to get a verdict and export.`,
	resultNotRestored: ( why ) => `The verdict saved with the job was not restored: ${why}.`,
	// two tabs on one job
	tabReadOnly: 'This job is open in another tab, which is editing it: this tab is read-only, so that no edit of either tab is lost. Take over to edit here (the other tab saves its work and becomes read-only).',
	tabReleased: 'Another tab took over this job: this tab is now read-only and everything you did here was saved. Take over to edit here again.',
	tabOtherOpened: 'This job was opened in another tab too: that tab is read-only while you edit here.',
	takeOver: 'Take over here',
	takingOver: 'Taking over: the other tab saves its work…',
	readOnlyEdit: 'This tab is read-only (the job is being edited in another tab): take over to edit here.',
	globalRmse: 'Global RMSE',
	localRmse: 'Local RMSE',
	overlap: 'Overlap',
	checkRegistration: 'Registration',
	checkPinned: 'Part pinned down',
	checkRepeatable: 'Repeatable',
	checkMoved: 'Points on the scan',
	checkCheck: 'Check',
	checkValue: 'Value',
	checkLimit: 'Limit',
	checkResult: 'Result',
	notMeasured: 'not measured',
	notRun: 'not run',
	pinned: 'yes',
	notPinned: 'no',
	movedCount: ( k, n ) => `${k} of ${n}`,
	limitAll: 'all',
	failedPoints: ( list ) => `not moved: point${list.length > 1 ? 's' : ''} ${list.map( ( i ) => i + 1 ).join( ', ' )}`,
	iterations: 'ICP iterations',
	limit: '≤',
	minimum: '≥',
	passed: 'pass',
	failedMark: 'fail',
	converged: 'converged',
	notConverged: 'stopped at the limit',

	// progress
	registering: 'Registering',
	progressLabel: 'Registration progress',
	readProgressLabel: 'File reading progress',
	progressText: ( p ) => `iteration ${p.iteration} of at most ${p.maxIterations}: RMSE ${p.rmseMm.toFixed( 3 )} mm, ${p.inliers.toLocaleString()} pairs`,
	visibilityText: ( v ) => `${v.gpuSamples.toLocaleString()} visible samples on the GPU, ${( v.agreement * 100 ).toFixed( 2 )} % agreement with the core's rasterizer (${( v.coverage * 100 ).toFixed( 1 )} % of the picture covered)`,

	// legend: what the 3D view draws (only what is on screen is listed)
	legendTitle: 'Scan to CAD distance (mm)',
	legendHeading: 'In the view',
	legendScan: 'scan points',
	legendScanFar: ( mm ) => `scan points over ${mm} mm from the CAD`,
	legendCad: 'CAD model',
	legendCadDimmed: 'CAD model (see-through)',
	legendVisible: 'visible samples: the CAD the scanner sees',
	legendP1: 'p1: approach point (torch start)',
	legendP2: 'p2: weld point on the CAD',
	legendPath: 'path between the weld points',
	legendApproach: 'approach line p1 to p2',
	legendFrames: 'torch frame: x yellow, y red, z green',
	legendSelected: 'selected point',
	legendWeld: 'weld point moved onto the scan',
	legendFailed: 'weld point that could not be moved',

	// layers the user can hide (accessible names; aria-pressed: shown)
	layersHeading: 'Layers',
	layerScan: 'Show scan',
	layerCad: 'Show CAD model',
	layerVisible: 'Show visible samples',
	layerPoints: 'Show tapped points',
	layerFrames: 'Show torch frames',
	layerWelds: 'Show moved weld points',

	// the step line: what to do next, always in one place
	step: ( k, n, text ) => `${k} of ${n}: ${text}`,
	stepOpen: 'open a CAD model and a scan (or press Open sample)',
	stepPoints: 'turn on "Add points" and tap the weld seam on the part',
	stepPointsOnline: 'turn on "Add points" and tap the weld seam on the scan',
	stepVisibility: 'press Compute visibility (from the scanner\'s side: Scanner view first), or Register, which computes it',
	stepRegister: 'press Register to fit the part to the scan and check the path',
	stepExport: 'GO: press Export XML or Export RAPID for the robot',
	stepNoGo: ( what ) => `NO-GO (${what}): correct the placement, the points or the scan, then Register again`,
	stepAdd: 'Adding points: tap the weld seam on the part; tap a point to select it. Press Add points again or Esc to stop.',
	stepRetap: ( i ) => i >= 0
		? `Moving point ${i + 1}: tap its new place on the part, or tap another point to pick that one. Esc cancels.`
		: 'Move point: tap the point to move, then its new place. Esc cancels.',
	stepGizmo: 'Placing the part: drag the handles; press the button again or Esc to stop.',
	stepBusyLoad: 'Reading the files…',
	stepBusyVisibility: 'Computing visibility…',
	stepBusyRegister: 'Registering the part to the scan…',
	stepReadOnly: 'Read-only: this job is being edited in another tab.',

	// seams (issue 14): the Seams panel
	seamsHeading: 'Seams',
	followEdge: 'Follow edge',
	seamFromPoints: 'Seam from points',
	noSeams: 'No seams: the weld points are the path. Press Follow edge and tap a seam\'s start and end on the CAD, or tap points and press Seam from points.',
	seamsWithPoints: ( n ) => `The ${n} weld point${n === 1 ? '' : 's'} of the list are welded last, as a tapped seam.`,
	seamName: ( k ) => `Name of seam ${k + 1}`,
	seamUp: ( k ) => `Move seam ${k + 1} up`,
	seamDown: ( k ) => `Move seam ${k + 1} down`,
	seamDelete: ( k ) => `Delete seam ${k + 1}`,
	seamUpText: 'Up',
	seamDownText: 'Down',
	seamDeleteText: 'Delete',
	seamWork: 'Work °',
	seamTravel: 'Travel °',
	seamRoll: 'Roll °',
	seamWorkName: ( k ) => `Work angle of seam ${k + 1}, degrees (empty: the bisector)`,
	seamTravelName: ( k ) => `Travel angle of seam ${k + 1}, degrees (positive push, negative drag)`,
	seamRollName: ( k ) => `Roll of seam ${k + 1}, degrees`,
	seamBisector: 'bisector',
	seamInfo: ( t ) => t ? `${t.kind === 'followed' ? 'followed edge' : 'tapped'}: ${t.points.length} points, ${t.lengthMm.toFixed( 1 )} mm` : 'not tagged',
	seamVerdict: ( v ) => v.go ? `GO${v.maxCorrectionMm !== null && v.maxCorrectionMm !== undefined ? `: moved at most ${v.maxCorrectionMm.toFixed( 3 )} mm onto the real seam` : ''}` : `NO-GO${v.failed.length ? `: ${v.failed.join( '; ' )}` : ': the part\'s checks failed'}`,
	seamDefaultName: ( k ) => `seam ${k}`,
	stepFollowStart: 'Follow edge: tap the start of the seam on the CAD (where its two faces meet). Esc cancels.',
	stepFollowEnd: 'Follow edge: now tap the end of the seam. Esc cancels.',
	seamStartTapped: 'Start tapped: now tap the end of the seam.',
	seamFollowed: ( name, t ) => `Seam '${name}' follows the edge: ${t.points.length} points over ${t.lengthMm.toFixed( 1 )} mm.`,
	seamFromPointsDone: ( name, n ) => `Seam '${name}' made of the ${n} tapped points.`,
	seamsNeedCad: 'Following an edge needs the CAD model or a scan: open one first.',
	seamMode: 'Seam mode',
	seamModeVerify: 'verify: the part must match the CAD',
	seamModeAdapt: 'adapt: follow the real seam',
	seamStep: 'Seam step, mm',
	seamConcavity: 'Seam minimum concavity, °',
	seamReach: 'Seam tap reach, mm',
	seamFitRadius: 'Seam fit radius, mm',
	seamMaxCorrection: 'Adapt: largest correction, mm',
	seamMaxResidual: 'Adapt: largest face residual, mm',
	seamMaxJump: 'Adapt: largest jump, mm',
	// the Robot panel (issue 15)
	robotHeading: 'Robot',
	robotModel: 'Robot model',
	robotNone: 'none (no reach check, no robot program)',
	robotOption: ( r ) => `${r.name} (reach ${Math.round( r.reachMm ).toLocaleString()} mm)`,
	robotCustom: ( name ) => `custom robot ${name}`.trim(),
	robotSampleCellButton: 'Sample cell (IRB 2600)',
	robotSampleCell: 'Set the sample cell',
	robotSetNone: 'No robot',
	robotPick: ( name ) => `Robot ${name}`,
	robotSetPose: 'Move robot base or torch',
	robotBaseMove: 'Move robot base',
	robotBaseRotate: 'Turn robot base',
	robotBaseHint: 'Robot base in the robot frame (robot_from_base): mm, and degrees about z, then y, then x.',
	robotTorchHint: 'Torch TCP on the flange (flange_from_tcp): mm and degrees, the same order.',
	robotPoseField: ( what, axis ) => `${what === 'base' ? 'Base' : 'Torch'} ${axis}${axis.startsWith( 'r' ) ? ', °' : ', mm'}`,
	robotNeedsVerdict: 'Register to check every target for reach.',
	robotReachSummary: ( name, reached, n ) => `${name}: ${reached} of ${n} targets reached`,
	robotTarget: 'Target',
	robotKind: ( kind ) => ( { approach: 'approach', weld: 'weld point', retreat: 'retreat' } )[ kind ] ?? kind,
	robotReachWord: ( r ) => ( { reached: 'reached', out_of_reach: 'out of reach', joint_limit: 'beyond a joint limit', flip: 'needs another configuration', jump: 'joint jump', wrist: 'near the wrist singularity' } )[ r ] ?? r,
	robotTargetInfo: ( i, kind, reach ) => `Point ${i + 1}, ${kind}: ${reach}.`,
	robotTargetPosed: ( i, kind, p ) => `Point ${i + 1}, ${kind}: joints ${p.jointsDeg.map( ( j ) => j.toFixed( 1 ) ).join( ', ' )}° (${p.configuration}).`,
	robotRestored: 'This verdict was reopened from the device: press Register to pose the robot and write its program.',
	robotLanguage: 'Program language',
	robotLanguageKrl: 'KUKA KRL (.src, .dat)',
	robotLanguageFanuc: 'Fanuc TP (.ls)',
	robotLanguageUr: 'Universal Robots URScript (.script)',
	robotLanguageJbi: 'Yaskawa INFORM (.jbi)',
	robotLanguageRapid: 'ABB RAPID (.mod)',
	robotProgram: 'Program preview',
	robotDownload: 'Download program',
	robotNoProgram: ( failed ) => `No program: the verdict is NO-GO (${failed.join( '; ' )}).`,
	robotRenamed: ( renamed ) => renamed.map( ( r ) => `; renamed '${r.original}' to '${r.written}'` ).join( '\n' ),
	legendTorch: 'torch along the tool\'s z at each seam point',
	legendSeam: 'seam line: on the CAD, and after Register the real seam on the scan',
	legendCorrection: ( mm ) => `real seam point, coloured by its correction: green 0 mm to red ${mm.toFixed( 2 )} mm or more`,

	// automatic placement (issue 17): Place automatically, the choice when the scan fits several
	// placements, Place by three points
	placeAuto: 'Place automatically',
	placeThree: 'Place by three points',
	placeProgressLabel: 'Placement progress',
	placing: 'Placing the part on the scan',
	placeProgressText: ( p ) => p.stage === 'candidates' ? `${p.total} candidate placements to fit` : p.stage === 'leaders' ? 'fitting the best placements again' : `candidate ${p.done} of ${p.total} fitted`,
	placed: ( p ) => `Placed automatically: ${( p.fitness * 100 ).toFixed( 1 )} % of the scan fits the CAD (RMSE ${p.rmseMm.toFixed( 3 )} mm). Press Register to check it.`,
	placeCancelled: 'Placement cancelled: the part stays where it was.',
	chooseHeading: 'Choose the placement',
	chooseText: 'The scan fits several placements about as well, and they put the weld points in different places, so none was taken. Preview each, then use the right one, or place the part by three points. Nothing is GO until you choose.',
	chooseOption: ( i, p ) => `${i === 0 ? 'Best fit' : `Placement ${i + 1}`}: ${( p.fitness * 100 ).toFixed( 1 )} % of the scan fits (RMSE ${p.rmseMm.toFixed( 3 )} mm)${i === 0 ? '' : `, weld points up to ${p.weldShiftMm.toFixed( 1 )} mm from the best fit's`}`,
	choosePreview: 'Preview',
	choosePreviewName: ( i ) => `Preview placement ${i + 1}`,
	chooseUse: 'Use this placement',
	chooseClose: 'Keep the part where it was',
	ambiguous: ( n ) => `The scan fits ${n} placements about as well: choose the right one.`,
	chooseDismissed: 'No placement chosen: the part stays where it was.',
	placementChosen: ( i, p ) => `Placement ${i + 1} used: ${( p.fitness * 100 ).toFixed( 1 )} % of the scan fits. Press Register to check it.`,
	stepChoose: 'Choose the placement: the scan fits several (preview each, use one, or place by three points).',
	stepBusyPlace: 'Placing the part on the scan…',
	stepThreeCad: ( n ) => `Place by three points: tap point ${n + 1} of 3 on the CAD model. Esc cancels.`,
	stepThreeScan: ( n ) => `Place by three points: now tap the matching point ${n + 1} of 3 on the scan (in the same order). Esc cancels.`,
	threePlaced: ( p ) => `Placed by three points: ${( p.fitness * 100 ).toFixed( 1 )} % of the scan fits (RMSE ${p.rmseMm.toFixed( 3 )} mm). Press Register to check it.`,
	threeCancelled: 'Place by three points cancelled: the part stays where it was.',

	// why a button is disabled (its tooltip)
	whyNeedFiles: 'Open a CAD model or a scan first.',
	whyNeedCad: 'Open a CAD model first.',
	whyNeedPoints: 'Add a weld point first.',
	whyNeedScanAndPoints: 'Open a scan and add at least one weld point first.',
	whyNothingToUndo: 'Nothing to undo.',
	whyNothingToRedo: 'Nothing to redo.',
	whyNoScannerView: 'This job has no scanner view: open a job file (its view is the scanner\'s), or orbit to the scanner\'s side.',
	whyNeedRegistration: 'Register first: the before / after view needs a registration.',
	whyNeedGo: 'Export needs a GO verdict: register first.',
	whyNoGo: 'The verdict is NO-GO: a path that failed its checks is not exported.',
	whyNeedSelection: 'Select a point first (tap it or pick it in the list).',
	whyFirstPoint: 'This is the first point already.',
	whyLastPoint: 'This is the last point already.',
	whyBusy: 'Wait until the current step ends.',
	whyNeedCadAndScan: 'Open a CAD model and a scan first.',
	whyChoosePlacement: 'Choose a placement first: the scan fits several.',
	whyNoStripes: 'The scan is not a stripe image: open one with its calibration and pose, or press Open sample stripe image.',

	// the verdict banner (3D view and toolbar)
	bannerNoGo: ( what ) => `NO-GO: ${what}`,
	bannerOnline: 'GO (online)',

	// messages
	loading: 'Loading the sample job…',
	sampleShown: 'Sample job loaded: a welded T-joint and its scan.',
	loaded: ( name ) => `Loaded ${name}.`,
	/** Loaded, but a file broke its format in a way that was read anyway (the core's warnings). */
	loadedWithWarnings: ( name, warnings ) => `Loaded ${name}, read leniently: ${warnings.join( ' ' )}`,
	cancelled: 'Registration cancelled.',
	tapMissed: 'That tap is not on the part: tap on the part itself.',
	needCad: 'Open a CAD model first.',
	needScan: 'Open a scan first.',
	needPoints: 'Add at least one weld point first.',
	exported: ( name ) => `Saved ${name}.`,
	fatal: ( m ) => `${m} Reload the page to go on.`,
	unknownFile: ( name ) => `Cannot tell what ${name} is: use the file inputs.`,
	notCad: ( name ) => `${name} is not a CAD model or a file its .gltf names: open it with its own input.`,
	unknownJson: ( name ) => `${name} is neither a scanner calibration ("weldpath_scanner") nor a scanner pose (16 numbers): open it as a job with the Job input.`,
	stripeNeedsCalibration: ( names ) => `${names.join( ', ' )} ${names.length > 1 ? 'are stripe images' : 'is a stripe image'} of the structured-light scanner: open ${names.length > 1 ? 'them' : 'it'} together with the scanner's calibration file (JSON with "weldpath_scanner") and ${names.length > 1 ? 'their poses' : 'its pose'} (robot_from_scanner, JSON).`,
	stripeCalibrations: ( names ) => `Several scanner calibrations were opened (${names.join( ', ' )}): open one calibration with the stripe images it belongs to.`,
	stripeNeedsPose: ( images, poses ) => `${images.length} stripe image${images.length > 1 ? 's' : ''} (${images.join( ', ' )}) came with ${poses.length} scanner pose file${poses.length === 1 ? '' : 's'}${poses.length ? ` (${poses.join( ', ' )})` : ''}: open one pose (robot_from_scanner) for all, or one per image (paired in name order).`,
	strayScannerFiles: ( names ) => `${names.join( ', ' )}: scanner calibration or pose files belong with stripe images (PNG); open them together.`,
	sampleStripesShown: 'Sample job loaded with a stripe image of the structured-light scanner as its scan.',
	openSampleStripes: 'Open sample stripe image',

	// the stripe image panel (the paper's Fig. 3)
	stripePanel: 'Stripe image',
	stripeSelect: 'Stripe image shown',
	stripeImageAlt: ( name ) => `Stripe image ${name} with the detected stripes drawn over it`,
	stripeCaption: ( d ) => {
		const s = d.stats;
		const left = s.groups_without_reference + s.groups_with_disagreeing_references;
		return `${d.name}: ${s.centres.toLocaleString()} stripe centres in ${s.segments.toLocaleString()} segments; ${s.indexed_segments.toLocaleString()} indexed from the reference stripe ${d.referenceIndex}, ${s.indexed_centres.toLocaleString()} points, ${s.triangles.toLocaleString()} triangles` +
			( left ? `; ${left} group${left > 1 ? 's' : ''} of stripes left unindexed (beyond an occlusion, no reference)` : '' ) + '.';
	},
	stripeKey: 'Colours: one per stripe index (the number); orange: the reference stripe; grey dashes: not indexed, left out of the scan.',
	sampleMissing: ( name, status ) => `The sample file ${name} is missing from this site (HTTP ${status}): open your own files instead.`,

	// starting over (accessible names)
	openSample: 'Open sample',
	newJob: 'New job',
	confirmReplace: 'Replace the open job? Its points and placement are not kept (use "Save job" first to keep them).',
	confirmReplaceCad: ( name, old, n, seams = 0 ) => {
		const what = [ n ? `${n} weld point${n > 1 ? 's' : ''} tapped` : '', seams ? `${seams} seam${seams > 1 ? 's' : ''}` : '' ].filter( Boolean ).join( ' and ' );
		const many = n + seams > 1;
		return `Open ${name} as the CAD model? The ${what} on ${old} ${many ? 'are' : 'is'} cleared (Undo brings ${old} back with ${many ? 'them' : 'it'}).`;
	},
	confirmReplaceScan: ( name ) => `Open ${name} as the scan? The verdict of the open scan is cleared (Undo brings that scan back; Register again for a verdict).`,
	keptJob: ( name ) => `${name} was not opened: the open job is as it was.`,
	replacedCad: ( name, old ) => `Opened ${name}: the points of ${old} were cleared. Undo brings them back.`,
	replacedFile: ( name, old ) => `Opened ${name} instead of ${old}. Undo brings ${old} back.`,
	sameCadKept: ( name, old ) => `Opened ${name}: the same part as ${old}, so the points are kept. Undo brings ${old} back.`,
	newJobDone: 'New job: open a CAD model and a scan.',

	// the core crashed and was restarted
	restarting: 'The weldpath core stopped: restarting it and reopening your files…',
	restarted: ( reason ) => `The weldpath core stopped (${reason}). It was restarted and your job reopened: files, points, placement and settings are kept. Register again to get the verdict.`,
	restartedWithoutJob: ( reason, why ) => `The weldpath core stopped (${reason}) and was restarted, but your files could not be reopened in it: ${why}. Open them again.`,

	// autosave (storage.js): the job is kept on this device
	restored: 'Your last job was restored from this device.',
	restoredVerdict: ( v ) => v
		? `Restored from this device. Before, the path ${v.go ? 'passed every check' : `failed: ${v.failed.join( '; ' )}`}${Number.isFinite( v.globalRmseMm ) ? ` (global RMSE ${v.globalRmseMm.toFixed( 3 )} mm)` : ''}. Register again to get the verdict and export.`
		: 'Restored from this device. Compute visibility, then register the part to the scan.',
	restoreMissing: ( names ) => `Your last job was restored, but this device could not keep ${names.join( ', ' )}: open ${names.length > 1 ? 'them' : 'it'} again and its points come back.`,
	restoreFailed: ( why ) => `The job saved on this device could not be reopened: ${why}. It is kept until you change something; open your files again or start a new job.`,
	storageRefused: 'This browser does not let the page keep your job (private window, or storage blocked): a reload will lose it. Use "Save job" to keep it.',
	storageFull: ( unsaved ) => `This device is out of room for ${unsaved.map( ( u ) => u.name ?? 'the job' ).filter( Boolean ).join( ', ' )}: after a reload you will be asked to open ${unsaved.length > 1 ? 'them' : 'it'} again. Points, placement and settings are kept.`,
	storageError: ( why ) => `Your job could not be saved on this device: ${why}. Use "Save job" to keep it.`,
	storageInfo: ( s ) => {
		if ( s.status === 'saved' ) return s.persisted === false
			? 'Your job is saved on this device as you work (the browser may clear it when space runs low).'
			: 'Your job is saved on this device as you work.';
		if ( s.status === 'full' ) return `Saved on this device, except ${s.unsaved.map( ( u ) => u.name ).filter( Boolean ).join( ', ' )} (no room).`;
		if ( s.status === 'refused' ) return 'Not saved on this device: the browser refuses storage.';
		if ( s.status === 'error' ) return 'Not saved on this device: saving failed.';
		return '';
	},
};

export const Strings = en;

/** The attributes a label can fill: data-string-NAME="key" sets NAME. */
export const STRING_ATTRIBUTES = [ 'aria-label', 'title', 'placeholder', 'alt' ];

/**
 * Fills the page's labels from Strings: each element's text from its data-string key, its
 * attributes from data-string-aria-label (and the other STRING_ATTRIBUTES). The app runs it
 * first thing, before the page is shown (style.css keeps the body hidden until
 * html[data-strings] is set here) and before any control is used.
 * @param {Document} doc
 */
export function applyStrings( doc ) {
	const text = ( key ) => {
		if ( typeof en[ key ] === 'string' ) return en[ key ];
		console.error( `strings.js has no text "${key}"` );
		return null;
	};
	for ( const el of doc.querySelectorAll( '[data-string]' ) ) {
		const value = text( el.dataset.string );
		if ( value !== null ) el.textContent = value;
	}
	for ( const name of STRING_ATTRIBUTES ) {
		for ( const el of doc.querySelectorAll( `[data-string-${name}]` ) ) {
			const value = text( el.getAttribute( `data-string-${name}` ) );
			if ( value !== null ) el.setAttribute( name, value );
		}
	}
	doc.documentElement.dataset.strings = 'applied';
}
