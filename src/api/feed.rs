//! The change feed as each transport serves it: the stored events after the
//! caller's last seen sequence number, if it gives one (a reconnect loses
//! nothing), then live events until shutdown or until the caller's key stops
//! working (revoked, expired), then the refusal that key would get now, so a
//! dashboard or robot learns why its feed ended.

use std::sync::Arc;

use futures_util::{future, stream, Stream, StreamExt};
use tokio_stream::wrappers::errors::BroadcastStreamRecvError;
use tokio_stream::wrappers::BroadcastStream;

use crate::auth::{Authenticator, Principal};
use crate::domain::LandmarkEvent;
use crate::registry::{Registry, RegistryError};

pub enum FeedItem {
    Event(LandmarkEvent),
    /// The watcher fell this many events behind and they were dropped.
    Lagged(u64),
    /// The last item: the caller's key no longer works.
    Ended(RegistryError),
}

/// Events a reconnect may replay; a watcher further behind is told it lagged
/// (and re-reads the listing), as a live watcher that falls behind is.
pub const MAX_REPLAY: usize = 10_000;

/// `caller`'s feed: the stored events after `after` (when given), then live ones.
pub fn feed(
    registry: &Arc<Registry>,
    auth: &Arc<Authenticator>,
    caller: &Principal,
    after: Option<i64>,
) -> impl Stream<Item = FeedItem> + Send + 'static {
    // subscribed before the replay is read, so no event falls between the two;
    // live events the replay already gave are skipped by sequence number
    let live = BroadcastStream::new(registry.subscribe());
    let last_replayed = Arc::new(std::sync::atomic::AtomicI64::new(i64::MIN));
    let replay = {
        let (registry, last) = (Arc::clone(registry), Arc::clone(&last_replayed));
        stream::once(async move {
            let Some(after) = after else {
                return Vec::new();
            };
            match registry.events_after(after, MAX_REPLAY).await {
                Ok((events, missed)) => {
                    if let Some(e) = events.last() {
                        last.store(e.sequence, std::sync::atomic::Ordering::SeqCst);
                    }
                    let mut items: Vec<FeedItem> =
                        events.into_iter().map(FeedItem::Event).collect();
                    if missed > 0 {
                        items.insert(0, FeedItem::Lagged(missed));
                    }
                    items
                }
                Err(e) => vec![FeedItem::Ended(e)],
            }
        })
        .flat_map(stream::iter)
    };
    let closing = registry.closing();
    let key_ends = auth.key_ends(caller);
    let stop = async move {
        tokio::select! {
            () = closing => {}
            () = key_ends => {}
        }
    };
    let live = live
        .filter(move |item| {
            let seen = last_replayed.load(std::sync::atomic::Ordering::SeqCst);
            future::ready(!matches!(item, Ok(e) if e.sequence <= seen))
        })
        .map(|item| match item {
            Ok(e) => FeedItem::Event(e),
            Err(BroadcastStreamRecvError::Lagged(n)) => FeedItem::Lagged(n),
        });
    // Before each event, the keys as of its write: a key revoked before it was
    // written (anywhere) ends the feed instead of receiving it.
    let (checker, checked) = (Arc::clone(auth), caller.clone());
    let events = replay
        .chain(live)
        .then(move |item| {
            let (auth, caller) = (Arc::clone(&checker), checked.clone());
            async move {
                let FeedItem::Event(e) = &item else {
                    return Some(item);
                };
                if caller.key_id.is_none() {
                    return Some(item);
                }
                let fresh = auth.refresh_before(e.at_ms).await;
                (fresh.is_ok() && auth.still_valid(&caller).is_ok()).then_some(item)
            }
        })
        .take_while(|item| future::ready(item.is_some()))
        .filter_map(future::ready)
        .take_until(stop);
    let (auth, caller) = (Arc::clone(auth), caller.clone());
    let why = stream::once(async move { auth.still_valid(&caller).err() })
        .filter_map(|refused| future::ready(refused.map(FeedItem::Ended)));
    events.chain(why)
}
