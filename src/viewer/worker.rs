//! The render thread: it renders the viewer's frame requests, newest first,
//! so that the window's input loop never waits for a frame.

use super::{render_request, Frame, FrameRequest};
use crate::fieldfile::LightField;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// A thread that renders [`FrameRequest`]s of one field, one at a time.
pub struct RenderWorker {
    requests: Option<Sender<FrameRequest>>,
    frames: Receiver<Frame>,
    handle: Option<JoinHandle<()>>,
}

impl RenderWorker {
    /// Starts the thread.
    pub fn spawn(field: Arc<LightField>) -> std::io::Result<RenderWorker> {
        let (req_tx, req_rx) = channel::<FrameRequest>();
        let (frame_tx, frame_rx) = channel::<Frame>();
        let handle = std::thread::Builder::new()
            .name("vlf-render".into())
            .spawn(move || {
                while let Ok(mut request) = req_rx.recv() {
                    // Only the newest request matters.
                    while let Ok(newer) = req_rx.try_recv() {
                        request = newer;
                    }
                    if frame_tx.send(render_request(&field, &request)).is_err() {
                        break;
                    }
                }
            })?;
        Ok(RenderWorker {
            requests: Some(req_tx),
            frames: frame_rx,
            handle: Some(handle),
        })
    }

    /// Queues a request; returns at once. False if the thread has stopped.
    pub fn submit(&self, request: FrameRequest) -> bool {
        self.requests
            .as_ref()
            .is_some_and(|tx| tx.send(request).is_ok())
    }

    /// A finished frame, if one is ready. `Err(())` if the thread has stopped.
    #[allow(clippy::result_unit_err)]
    pub fn try_recv(&self) -> Result<Option<Frame>, ()> {
        match self.frames.try_recv() {
            Ok(f) => Ok(Some(f)),
            Err(std::sync::mpsc::TryRecvError::Empty) => Ok(None),
            Err(std::sync::mpsc::TryRecvError::Disconnected) => Err(()),
        }
    }

    /// Waits up to `timeout` for a finished frame.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Frame> {
        self.frames.recv_timeout(timeout).ok()
    }
}

impl Drop for RenderWorker {
    fn drop(&mut self) {
        self.requests = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
