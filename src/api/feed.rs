//! The change feed as each transport serves it: live events until shutdown or
//! until the caller's key stops working (revoked, expired), then the refusal that
//! key would get now, so a dashboard or robot learns why its feed ended.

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

/// `caller`'s feed, from now on.
pub fn feed(
    registry: &Registry,
    auth: &Arc<Authenticator>,
    caller: &Principal,
) -> impl Stream<Item = FeedItem> + Send + 'static {
    let closing = registry.closing();
    let key_ends = auth.key_ends(caller);
    let stop = async move {
        tokio::select! {
            () = closing => {}
            () = key_ends => {}
        }
    };
    let events = BroadcastStream::new(registry.subscribe())
        .take_until(stop)
        .map(|item| match item {
            Ok(e) => FeedItem::Event(e),
            Err(BroadcastStreamRecvError::Lagged(n)) => FeedItem::Lagged(n),
        });
    let (auth, caller) = (Arc::clone(auth), caller.clone());
    let why = stream::once(async move { auth.still_valid(&caller).err() })
        .filter_map(|refused| future::ready(refused.map(FeedItem::Ended)));
    events.chain(why)
}
