//! The live WebSocket of the browser (`/api/designs/{id}/live`): binary frames of
//! [`flyknot::output::scene`], and reconnection with backoff that resumes from the revision shown
//! (at once and from no revision when a scene patch did not fit the scene shown).

use std::cell::RefCell;
use std::rc::Rc;

use flyknot::output::wire::{self, ServerMsg};
use wasm_bindgen::JsCast as _;
use wasm_bindgen::prelude::Closure;
use web_sys::{BinaryType, CloseEvent, MessageEvent, WebSocket};

use crate::editor::Editor;

/// Longest wait between reconnection attempts (s).
const MAX_BACKOFF_S: f64 = 8.0;

/// What the socket's callbacks report.
enum Event {
    Open,
    Frame(Vec<u8>),
    Closed(String),
}

/// Callbacks kept alive while their socket is.
struct Handlers {
    _open: Closure<dyn FnMut()>,
    _message: Closure<dyn FnMut(MessageEvent)>,
    _close: Closure<dyn FnMut(CloseEvent)>,
}

/// The connection to the server.
pub struct Connection {
    url: String,
    ctx: egui::Context,
    socket: Option<WebSocket>,
    handlers: Option<Handlers>,
    events: Rc<RefCell<Vec<Event>>>,
    attempts: u32,
    retry_at_s: Option<f64>,
    /// The largest frame decoded so far: its size (bytes), when its decoding began and how
    /// long it took (ms, page time), for the probe (a first scene's wait, split).
    pub largest_decode: Option<(usize, f64, f64)>,
}

fn now_s() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now() / 1000.0)
}

impl Connection {
    /// The connection to the live socket at `url` (`ws://host/api/designs/{id}/live`) that the
    /// page opened before the editor loaded (`socket`), with the frames that arrived since
    /// (`early`, array buffers): the server plans and sends the scene while the wasm compiles.
    /// Reconnections open `url` again.
    pub fn adopt(
        url: String,
        ctx: egui::Context,
        socket: WebSocket,
        early: &js_sys::Array,
    ) -> Connection {
        let mut c = Connection {
            url,
            ctx,
            socket: None,
            handlers: None,
            events: Rc::default(),
            attempts: 0,
            retry_at_s: None,
            largest_decode: None,
        };
        {
            let mut events = c.events.borrow_mut();
            let state = socket.ready_state();
            if state != WebSocket::CONNECTING {
                events.push(Event::Open);
            }
            for frame in early.iter() {
                if let Ok(buf) = frame.dyn_into::<js_sys::ArrayBuffer>() {
                    events.push(Event::Frame(js_sys::Uint8Array::new(&buf).to_vec()));
                }
            }
            if state == WebSocket::CLOSING || state == WebSocket::CLOSED {
                events.push(Event::Closed("closed before the editor started".to_owned()));
            }
        }
        c.listen(socket);
        c.ctx.request_repaint();
        c
    }

    fn open(&mut self, since: Option<&str>) {
        let url = match since {
            Some(rev) => format!("{}?since={rev}", self.url),
            None => self.url.clone(),
        };
        let socket = match WebSocket::new(&url) {
            Ok(s) => s,
            Err(e) => {
                self.events
                    .borrow_mut()
                    .push(Event::Closed(format!("cannot open the socket: {e:?}")));
                return;
            }
        };
        self.listen(socket);
    }

    /// Handles `socket`'s events from now on (its frames as array buffers).
    fn listen(&mut self, socket: WebSocket) {
        socket.set_binary_type(BinaryType::Arraybuffer);
        let (events, ctx) = (self.events.clone(), self.ctx.clone());
        let open = Closure::<dyn FnMut()>::new(move || {
            events.borrow_mut().push(Event::Open);
            ctx.request_repaint();
        });
        let (events, ctx) = (self.events.clone(), self.ctx.clone());
        let message = Closure::<dyn FnMut(MessageEvent)>::new(move |e: MessageEvent| {
            if let Ok(buf) = e.data().dyn_into::<js_sys::ArrayBuffer>() {
                events
                    .borrow_mut()
                    .push(Event::Frame(js_sys::Uint8Array::new(&buf).to_vec()));
                ctx.request_repaint();
            }
        });
        let (events, ctx) = (self.events.clone(), self.ctx.clone());
        let close = Closure::<dyn FnMut(CloseEvent)>::new(move |e: CloseEvent| {
            let reason = if e.reason().is_empty() {
                format!("closed ({})", e.code())
            } else {
                e.reason()
            };
            events.borrow_mut().push(Event::Closed(reason));
            ctx.request_repaint();
        });
        socket.set_onopen(Some(open.as_ref().unchecked_ref()));
        socket.set_onmessage(Some(message.as_ref().unchecked_ref()));
        socket.set_onclose(Some(close.as_ref().unchecked_ref()));
        self.handlers = Some(Handlers {
            _open: open,
            _message: message,
            _close: close,
        });
        self.socket = Some(socket);
    }

    /// Stops listening to the socket and forgets it; returns it.
    fn detach(&mut self) -> Option<WebSocket> {
        let socket = self.socket.take();
        if let Some(s) = &socket {
            s.set_onopen(None);
            s.set_onmessage(None);
            s.set_onclose(None);
        }
        self.handlers = None;
        socket
    }

    /// Hands what arrived to the editor, sends its queued edits, and reconnects when due.
    pub fn poll(&mut self, ed: &mut Editor) {
        let events = std::mem::take(&mut *self.events.borrow_mut());
        for ev in events {
            match ev {
                Event::Open => self.attempts = 0,
                Event::Frame(frame) => {
                    let began = now_s();
                    let decoded = wire::decode::<ServerMsg>(&frame);
                    if self
                        .largest_decode
                        .is_none_or(|(bytes, ..)| frame.len() > bytes)
                    {
                        let ms = |s: f64| s * 1000.0;
                        self.largest_decode = Some((frame.len(), ms(began), ms(now_s() - began)));
                    }
                    match decoded {
                        Ok(msg) => ed.receive(msg),
                        Err(e) => {
                            ed.notice = Some(format!("unreadable message from the server: {e}"));
                        }
                    }
                }
                Event::Closed(reason) => {
                    self.detach();
                    let wait = (0.5 * 2f64.powi(self.attempts.min(5) as i32)).min(MAX_BACKOFF_S);
                    self.attempts += 1;
                    self.retry_at_s = Some(now_s() + wait);
                    ed.disconnected(reason, wait as f32);
                }
            }
        }
        if self.socket.is_some()
            && let Some(reason) = &ed.resync
        {
            let reason = format!("out of sync with the server ({reason}): reloading the scene");
            if let Some(s) = self.detach() {
                // `close()` without a code cannot fail; the socket is dropped either way.
                let _ = s.close();
            }
            self.retry_at_s = Some(0.0);
            ed.disconnected(reason, 0.0);
        }
        self.flush(ed);
        if let Some(at) = self.retry_at_s {
            let now = now_s();
            if now >= at {
                self.retry_at_s = None;
                ed.connection = crate::editor::Connection::Connecting;
                let since = ed.resume_from();
                ed.resync = None;
                self.open(since.as_deref());
            } else if let crate::editor::Connection::Closed { retry_in_s, .. } = &mut ed.connection
            {
                *retry_in_s = (at - now) as f32;
                self.ctx
                    .request_repaint_after(std::time::Duration::from_millis(250));
            }
        }
    }

    /// Sends the editor's queued messages now (called after each frame's UI too, so that an
    /// edit made in a frame leaves before the frame is drawn, not a frame later).
    pub fn flush(&mut self, ed: &mut Editor) {
        let open = self
            .socket
            .as_ref()
            .is_some_and(|s| s.ready_state() == WebSocket::OPEN);
        if open {
            for msg in std::mem::take(&mut ed.outbox) {
                let sent = wire::encode(&msg).map_err(|e| e.to_string()).and_then(|f| {
                    self.socket
                        .as_ref()
                        .map_or(Err("no socket".to_owned()), |s| {
                            s.send_with_u8_array(&f).map_err(|e| format!("{e:?}"))
                        })
                });
                if let Err(e) = sent {
                    ed.notice = Some(format!("could not send an edit: {e}"));
                }
            }
        } else if !ed.outbox.is_empty() && self.socket.is_none() {
            ed.outbox.clear();
            ed.disconnected("offline".to_owned(), 0.0);
        }
    }
}
