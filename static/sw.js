// weldpath's service worker: the shop floor may be offline. Same-origin GET requests go to the
// network first (so an updated site is used at once) and fall back to the copy cached on the
// last visit. Nothing is ever fetched from another origin.

const CACHE = 'weldpath-v1';

self.addEventListener( 'install', () => self.skipWaiting() );
self.addEventListener( 'activate', ( event ) => event.waitUntil( self.clients.claim() ) );

self.addEventListener( 'fetch', ( event ) => {
	const request = event.request;
	if ( request.method !== 'GET' || new URL( request.url ).origin !== self.location.origin ) return;
	event.respondWith( fetch( request ).then( ( response ) => {
		if ( response.ok ) {
			const copy = response.clone();
			event.waitUntil( caches.open( CACHE ).then( ( cache ) => cache.put( request, copy ) ) );
		}
		return response;
	}, () => caches.match( request ).then( ( cached ) => cached ?? Response.error() ) ) );
} );
