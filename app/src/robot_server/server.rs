//! The network half of `umr robot`: a WebSocket listener (tokio + tokio-tungstenite, no
//! subprotocol, so browsers connect), one reader and one writer task per client, and the
//! control loop that ticks the [`Hub`] every control period. It runs on its own thread, so the
//! command line and the tests drive it from synchronous code.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use futures_util::{SinkExt, StreamExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio_tungstenite::tungstenite::Message;
use umr_core::robot::rosbridge::{Level, Op};

use super::config::{ServerConfig, ServerError};
use super::hub::{Flow, Hub, HubStats};

type SharedHub = Arc<Mutex<Hub>>;

fn lock(hub: &SharedHub) -> MutexGuard<'_, Hub> {
    hub.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running server; dropping it stops it.
#[derive(Debug)]
pub struct RobotServer {
    addr: SocketAddr,
    hub: SharedHub,
    shutdown: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RobotServer {
    /// Validate `config`, bind, and serve on a new thread.
    ///
    /// # Errors
    /// Invalid settings, an address that cannot be bound, or no runtime.
    pub fn start(config: ServerConfig) -> Result<Self, ServerError> {
        config.validate()?;
        let listen = config.listen;
        let std_listener =
            std::net::TcpListener::bind(listen).map_err(|source| ServerError::Bind {
                addr: listen,
                source,
            })?;
        std_listener
            .set_nonblocking(true)
            .map_err(|source| ServerError::Bind {
                addr: listen,
                source,
            })?;
        let addr = std_listener
            .local_addr()
            .map_err(|source| ServerError::Bind {
                addr: listen,
                source,
            })?;
        let period = config.control_period;
        let hub: SharedHub = Arc::new(Mutex::new(Hub::new(config)));
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(ServerError::Runtime)?;
        let (shutdown, mut stop) = watch::channel(false);
        let task_hub = Arc::clone(&hub);
        let thread = std::thread::Builder::new()
            .name("umr-robot".into())
            .spawn(move || {
                runtime.block_on(async move {
                    let listener = match TcpListener::from_std(std_listener) {
                        Ok(l) => l,
                        Err(e) => {
                            eprintln!("umr robot: {e}");
                            return;
                        }
                    };
                    tokio::spawn(control_loop(Arc::clone(&task_hub), period, stop.clone()));
                    loop {
                        tokio::select! {
                            accepted = listener.accept() => {
                                if let Ok((stream, _)) = accepted {
                                    let _ = stream.set_nodelay(true);
                                    tokio::spawn(serve_client(stream, Arc::clone(&task_hub)));
                                }
                            }
                            _ = stop.changed() => break,
                        }
                    }
                });
                runtime.shutdown_timeout(std::time::Duration::from_millis(200));
            })
            .map_err(ServerError::Runtime)?;
        Ok(Self {
            addr,
            hub,
            shutdown,
            thread: Some(thread),
        })
    }

    /// The address it listens on.
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The WebSocket URL of the server.
    #[must_use]
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// Counters so far.
    #[must_use]
    pub fn stats(&self) -> HubStats {
        lock(&self.hub).stats()
    }

    /// Look at the hub (the simulated robot, the gate).
    pub fn with_hub<T>(&self, f: impl FnOnce(&Hub) -> T) -> T {
        f(&lock(&self.hub))
    }

    /// Stop serving and wait for the thread.
    pub fn stop(mut self) {
        self.shutdown_now();
    }

    fn shutdown_now(&mut self) {
        let _ = self.shutdown.send(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RobotServer {
    fn drop(&mut self) {
        self.shutdown_now();
    }
}

async fn control_loop(
    hub: SharedHub,
    period: std::time::Duration,
    mut stop: watch::Receiver<bool>,
) {
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = interval.tick() => lock(&hub).tick(Instant::now()),
            _ = stop.changed() => break,
        }
    }
}

async fn serve_client(stream: TcpStream, hub: SharedHub) {
    let Ok(ws) = tokio_tungstenite::accept_async(stream).await else {
        return;
    };
    let (mut sink, mut source) = ws.split();
    let (client, outbox) = lock(&hub).connect();
    let writer_outbox = Arc::clone(&outbox);
    let writer = tokio::spawn(async move {
        loop {
            let (batch, due) = writer_outbox.take(Instant::now());
            if batch.is_empty() {
                if writer_outbox.is_closed() {
                    break;
                }
                match due {
                    Some(due) => {
                        tokio::select! {
                            () = writer_outbox.notify.notified() => {}
                            () = tokio::time::sleep_until(due.into()) => {}
                        }
                    }
                    None => writer_outbox.notify.notified().await,
                }
                continue;
            }
            for text in batch {
                if sink.feed(Message::text(text.as_ref())).await.is_err() {
                    return;
                }
            }
            if sink.flush().await.is_err() {
                return;
            }
        }
        let _ = sink.close().await;
    });
    while let Some(message) = source.next().await {
        let flow = match message {
            Ok(Message::Text(text)) => {
                lock(&hub).handle_text(client, text.as_str(), Instant::now())
            }
            Ok(Message::Binary(_)) => {
                let status = Op::status(
                    Level::Error,
                    None,
                    "binary (CBOR) messages are not supported; send JSON text",
                );
                outbox.reply(Arc::from(status.to_text()));
                Flow::Continue
            }
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => Flow::Continue,
        };
        if flow == Flow::Close {
            // Let the writer deliver the status that says why.
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            break;
        }
    }
    lock(&hub).disconnect(client);
    let _ = writer.await;
}
