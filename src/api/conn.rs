//! REST connections served with the limits `axum::serve` does not set (issue 14):
//! a deadline for a request's headers, an idle timeout (no byte either way while
//! no request is being handled: a request waiting for a landmark's lock or
//! computing is never cut; an open change feed stays alive by its keep-alive
//! comments), a deadline for each request's whole handling (slow bodies), and a
//! cap on open connections.

use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use axum::extract::connect_info::ConnectInfo;
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::time::{Instant, Sleep};

use super::tls::Peer;

/// Connection limits of the REST listener.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConnectionLimits {
    /// Time a client has to send a request's headers.
    pub header_timeout: Duration,
    /// A connection with no byte read or written for this long, and no request
    /// being handled, is closed.
    pub idle_timeout: Duration,
    /// Time a request (body included) may take before it is answered; a long
    /// response body, like the change feed, is not counted.
    pub request_timeout: Duration,
    /// Open connections at most; further ones wait in the kernel's backlog.
    pub max_connections: usize,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self {
            header_timeout: Duration::from_secs(10),
            idle_timeout: Duration::from_secs(60),
            request_timeout: Duration::from_secs(300),
            max_connections: 1024,
        }
    }
}

/// Serve `app` on `listener` until `shutdown`, then let open requests finish.
pub async fn serve<L>(
    mut listener: L,
    app: Router,
    limits: ConnectionLimits,
    shutdown: impl Future<Output = ()> + Send,
) where
    L: axum::serve::Listener<Addr = std::net::SocketAddr>,
{
    let app = app.layer(tower_http::timeout::TimeoutLayer::with_status_code(
        axum::http::StatusCode::REQUEST_TIMEOUT,
        limits.request_timeout,
    ));
    let slots = Arc::new(tokio::sync::Semaphore::new(limits.max_connections.max(1)));
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    tokio::pin!(shutdown);
    loop {
        let slot = tokio::select! {
            slot = slots.clone().acquire_owned() => match slot {
                Ok(s) => s,
                Err(_) => break,
            },
            () = &mut shutdown => break,
        };
        let (io, peer) = tokio::select! {
            accepted = listener.accept() => accepted,
            () = &mut shutdown => break,
        };
        let busy = Arc::new(AtomicUsize::new(0));
        let service = Counted {
            inner: hyper_util::service::TowerToHyperService::new(tower::Layer::layer(
                &axum::Extension(ConnectInfo(Peer(peer))),
                app.clone(),
            )),
            busy: busy.clone(),
        };
        let mut http = hyper::server::conn::http1::Builder::new();
        http.timer(TokioTimer::new())
            .header_read_timeout(limits.header_timeout);
        // no upgrades: the API has no WebSocket routes
        let connection = http.serve_connection(
            TokioIo::new(Idle::new(io, limits.idle_timeout, busy)),
            service,
        );
        let watched = graceful.watch(connection);
        tokio::spawn(async move {
            if let Err(e) = watched.await {
                tracing::debug!(%peer, error = %e, "connection ended");
            }
            drop(slot);
        });
    }
    // in-flight requests finish; open feeds end with the registry's shutdown
    graceful.shutdown().await;
}

/// A connection's service that counts the requests being handled (their body
/// read, their answer not yet ready), so the idle timeout leaves a connection
/// alone while its request waits for a lock or computes. A body that stalls is
/// still idle.
struct Counted<S> {
    inner: S,
    busy: Arc<AtomicUsize>,
}

/// One request on its way: counted as being handled from the end of its body
/// until its answer is ready or it is dropped.
struct Handling {
    busy: Arc<AtomicUsize>,
    counted: std::sync::atomic::AtomicBool,
}

impl Handling {
    fn start(&self) {
        if !self.counted.swap(true, Ordering::SeqCst) {
            self.busy.fetch_add(1, Ordering::SeqCst);
        }
    }

    fn stop(&self) {
        if self.counted.swap(false, Ordering::SeqCst) {
            self.busy.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// Ends the request's handling however its answer's future ends.
struct Answering(Arc<Handling>);

impl Drop for Answering {
    fn drop(&mut self) {
        self.0.stop();
    }
}

/// A request body that starts its request's handling once it has been read.
struct Tracked<B> {
    inner: B,
    handling: Arc<Handling>,
}

impl<B: hyper::body::Body + Unpin> hyper::body::Body for Tracked<B> {
    type Data = B::Data;
    type Error = B::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<hyper::body::Frame<B::Data>, B::Error>>> {
        let frame = Pin::new(&mut self.inner).poll_frame(cx);
        if matches!(frame, Poll::Ready(None)) || self.inner.is_end_stream() {
            self.handling.start();
        }
        frame
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> hyper::body::SizeHint {
        self.inner.size_hint()
    }
}

impl<S> hyper::service::Service<axum::http::Request<hyper::body::Incoming>> for Counted<S>
where
    S: hyper::service::Service<axum::http::Request<Tracked<hyper::body::Incoming>>>,
    S::Future: Send + 'static,
{
    type Response = S::Response;
    type Error = S::Error;
    type Future = Pin<Box<dyn Future<Output = Result<S::Response, S::Error>> + Send>>;

    fn call(&self, request: axum::http::Request<hyper::body::Incoming>) -> Self::Future {
        let handling = Arc::new(Handling {
            busy: self.busy.clone(),
            counted: false.into(),
        });
        let request = request.map(|inner| {
            if hyper::body::Body::is_end_stream(&inner) {
                handling.start();
            }
            Tracked {
                inner,
                handling: handling.clone(),
            }
        });
        let answering = Answering(handling);
        let response = self.inner.call(request);
        Box::pin(async move {
            let answered = response.await;
            drop(answering);
            answered
        })
    }
}

/// A stream that fails once no byte has moved either way for `timeout` while
/// no request is being handled.
struct Idle<S> {
    inner: S,
    timeout: Duration,
    deadline: Pin<Box<Sleep>>,
    busy: Arc<AtomicUsize>,
}

impl<S> Idle<S> {
    fn new(inner: S, timeout: Duration, busy: Arc<AtomicUsize>) -> Self {
        Self {
            inner,
            timeout,
            deadline: Box::pin(tokio::time::sleep(timeout)),
            busy,
        }
    }

    fn moved(&mut self) {
        self.deadline.as_mut().reset(Instant::now() + self.timeout);
    }

    /// `Pending` from the inner stream: an error once the deadline has passed.
    fn idle(&mut self, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        loop {
            match self.deadline.as_mut().poll(cx) {
                Poll::Ready(()) if self.busy.load(Ordering::SeqCst) > 0 => self.moved(),
                Poll::Ready(()) => {
                    return Poll::Ready(Err(std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        "connection idle",
                    )))
                }
                Poll::Pending => return Poll::Pending,
            }
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for Idle<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        match Pin::new(&mut self.inner).poll_read(cx, buf) {
            Poll::Ready(r) => {
                if buf.filled().len() > before {
                    self.moved();
                }
                Poll::Ready(r)
            }
            Poll::Pending => self.idle(cx),
        }
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for Idle<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        match Pin::new(&mut self.inner).poll_write(cx, buf) {
            Poll::Ready(r) => {
                if matches!(r, Ok(n) if n > 0) {
                    self.moved();
                }
                Poll::Ready(r)
            }
            Poll::Pending => match self.idle(cx) {
                Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
                _ => Poll::Pending,
            },
        }
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    /// What the server sent before closing, or `None` if still open after `within`.
    async fn answer(stream: &mut tokio::net::TcpStream, within: Duration) -> Option<String> {
        let mut got = Vec::new();
        let mut buf = [0u8; 1024];
        let deadline = Instant::now() + within;
        loop {
            match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
                Ok(Ok(0)) | Ok(Err(_)) => return Some(String::from_utf8_lossy(&got).into()),
                Ok(Ok(n)) => got.extend_from_slice(&buf[..n]),
                Err(_) => return None,
            }
        }
    }

    /// A request that computes for longer than the idle timeout is answered; a
    /// stalled body and an idle keep-alive connection are still cut.
    #[tokio::test]
    async fn idle_timeout_counts_only_between_requests() {
        let app = Router::new().route(
            "/slow",
            axum::routing::post(|body: String| async move {
                tokio::time::sleep(Duration::from_millis(1500)).await;
                format!("done {}", body.len())
            }),
        );
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let limits = ConnectionLimits {
            idle_timeout: Duration::from_millis(300),
            ..ConnectionLimits::default()
        };
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(serve(listener, app, limits, async {
            stopped.await.ok();
        }));

        let mut slow = tokio::net::TcpStream::connect(addr).await.unwrap();
        slow.write_all(b"POST /slow HTTP/1.1\r\nHost: x\r\ncontent-length: 2\r\n\r\nab")
            .await
            .unwrap();
        let mut stalled = tokio::net::TcpStream::connect(addr).await.unwrap();
        stalled
            .write_all(b"POST /slow HTTP/1.1\r\nHost: x\r\ncontent-length: 9\r\n\r\nab")
            .await
            .unwrap();

        // answered after 1.5 s of handling, then idle again and closed
        let slow_answer = answer(&mut slow, Duration::from_secs(10)).await.unwrap();
        assert!(slow_answer.starts_with("HTTP/1.1 200"), "{slow_answer}");
        assert!(slow_answer.ends_with("done 2"), "{slow_answer}");
        let stalled_answer = answer(&mut stalled, Duration::from_secs(10))
            .await
            .expect("a stalled body is cut");
        assert!(!stalled_answer.contains("done"), "{stalled_answer}");
        stop.send(()).unwrap();
        server.await.unwrap();
    }
}
