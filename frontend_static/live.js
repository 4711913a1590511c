// A session's live event stream (WS /api/sessions/{id}/events) that reconnects by itself.
//
// The server sends a snapshot (the session and every iteration after `since`), then each
// iteration and state change as it commits. When the stream drops (network, server restart,
// or `CloseCode.fell_behind`: this watcher fell behind) it reconnects with `since` = the last
// iteration seen, so the snapshot fills exactly the gap: no iteration is missed or repeated.

import * as api from "./api.js";
import { CloseCode } from "./constants.js";

const RETRY_MS = [500, 1000, 2000, 4000, 8000];

export class SessionStream {
  /**
   * handlers: snapshot(session, iterations), iteration(iteration, session), session(session),
   * status(status, attempt) with status "connecting", "live" or "reconnecting",
   * notFound(). A refused token signs the clinician out (api.refused).
   */
  constructor(sessionId, handlers) {
    this.sessionId = sessionId;
    this.handlers = handlers;
    this.since = 0;
    this.attempt = 0;
    this.socket = null;
    this.timer = null;
    this.closed = false;
    this.everLive = false;
  }

  start(since = 0) {
    this.since = since;
    this.open();
    return this;
  }

  /** Stop for good (the view is leaving, or the session has ended). */
  close() {
    this.closed = true;
    clearTimeout(this.timer);
    if (this.socket) {
      this.socket.onclose = null;
      this.socket.close(CloseCode.normal, "view closed");
      this.socket = null;
    }
  }

  open() {
    if (this.closed) return;
    this.handlers.status?.(this.everLive ? "reconnecting" : "connecting", this.attempt);
    const socket = new WebSocket(api.eventsUrl(this.sessionId, this.since), api.socketProtocols());
    this.socket = socket;
    let refusal = null;
    socket.onmessage = (message) => {
      let event;
      try {
        event = JSON.parse(message.data);
      } catch {
        return;
      }
      if (event.type === "snapshot") {
        this.attempt = 0;
        this.everLive = true;
        const fresh = event.iterations.filter((it) => it.index > this.since);
        if (fresh.length) this.since = fresh[fresh.length - 1].index;
        this.handlers.status?.("live", 0);
        this.handlers.snapshot?.(event.session, fresh);
      } else if (event.type === "iteration") {
        if (event.iteration.index <= this.since) return;
        this.since = event.iteration.index;
        this.handlers.iteration?.(event.iteration, event.session);
      } else if (event.type === "session") {
        this.handlers.session?.(event.session);
      } else if (event.type === "error") {
        refusal = event;
      }
    };
    socket.onclose = (close) => {
      this.socket = null;
      if (this.closed) return;
      if (close.code === CloseCode.not_signed_in) return api.refused(refusal?.code);
      if (close.code === CloseCode.not_found) return this.handlers.notFound?.();
      const delay =
        close.code === CloseCode.fell_behind ? 0 : RETRY_MS[Math.min(this.attempt, RETRY_MS.length - 1)];
      this.attempt += 1;
      this.handlers.status?.("reconnecting", this.attempt);
      this.timer = setTimeout(() => this.open(), delay);
    };
  }
}
