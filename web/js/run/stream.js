// The run panel's WebSocket client (GET /ws/runs/{id}, docs/api.md) and its sessions. A
// session is what the plots show now (one run, or an overlay); opening another closes the
// previous one's sockets and timers, so nothing late of it reaches the page.
import { api } from '../api.js';
import { RunData } from '../plots.js';

function closeSocket(ws) {
  ws.onmessage = null;
  ws.onclose = null;
  ws.onerror = null;
  if (ws.readyState === WebSocket.CONNECTING) ws.onopen = () => ws.close();
  else if (ws.readyState === WebSocket.OPEN) ws.close();
}

// onOpen(): a new session replaced the previous one.
export function createSessions({ onOpen }) {
  let current = null;
  return {
    current: () => current,
    // A new session, mode 'single' or 'overlay': {mode, sockets, timers, entries, closed}.
    open(mode) {
      if (current) {
        current.closed = true;
        current.sockets.forEach(closeSocket);
        current.timers.forEach((t) => clearTimeout(t));
      }
      current = { mode, sockets: [], timers: [], entries: [], closed: false };
      onOpen();
      return current;
    },
  };
}

const parse = (ev) => {
  try {
    return JSON.parse(ev.data);
  } catch {
    return null;
  }
};

// Follows a run from its first sample: entry.data gets every "samples" frame. handlers:
//   layout(entry)      the first frame carried the columns' layout and entry had none
//   samples(entry)     rows were added
//   dropped(entry)     the server skipped frames for this browser (entry.dropped, droppedRows)
//   done(entry, msg)   the run is final: msg {status, metrics}
//   lost(entry)        the socket closed before "done"
export function follow(session, entry, handlers) {
  const ws = new WebSocket(api.streamUrl(entry.id, 'start'));
  session.sockets.push(ws);
  ws.onmessage = (ev) => {
    if (session.closed) return;
    const msg = parse(ev);
    if (!msg) return;
    if (msg.type === 'samples') {
      if (!entry.layout && Array.isArray(msg.layout)) {
        entry.layout = msg.layout;
        if (handlers.layout) handlers.layout(entry);
      }
      entry.data.append(msg);
      handlers.samples(entry);
    } else if (msg.type === 'dropped') {
      entry.dropped = typeof msg.total_frames === 'number' ? msg.total_frames : entry.dropped + (msg.frames || 0);
      entry.droppedRows += msg.rows || 0;
      handlers.dropped(entry);
    } else if (msg.type === 'done') {
      entry.doneMsg = msg;
      handlers.done(entry, msg);
    }
  };
  ws.onclose = () => {
    if (session.closed || entry.doneMsg) return;
    handlers.lost(entry);
  };
  ws.onerror = () => {};
}

// Every stored row of a finished run again (the replay is paced by this client, so
// nothing is dropped); resolves to the new RunData, or null when the stream fails.
export function replayAll(session, entry) {
  return new Promise((resolve) => {
    const data = new RunData(['t', ...entry.data.names]);
    const ws = new WebSocket(api.streamUrl(entry.id, 'start'));
    session.sockets.push(ws);
    let done = false;
    ws.onmessage = (ev) => {
      const msg = parse(ev);
      if (!msg) return;
      if (msg.type === 'samples') data.append(msg);
      else if (msg.type === 'done') {
        done = true;
        resolve(data);
      }
    };
    ws.onclose = () => {
      if (!done) resolve(null);
    };
    ws.onerror = () => {};
  });
}
