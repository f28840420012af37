//! Long Rust calls (a flight, the grasp search) run on a worker thread while the calling thread
//! waits outside the GIL. About every 100 ms it takes the GIL to let Python handle its signals —
//! Ctrl-C cancels the work through its [`Progress`] and the `KeyboardInterrupt` comes back within
//! a tick — and to call the optional progress callback `progress(done, total)`.

use std::sync::mpsc::{RecvTimeoutError, channel};
use std::time::Duration;

use hydrus_core::Progress;
use pyo3::prelude::*;

use crate::errors::to_py;

/// How often the waiting thread checks for signals and reports progress.
const TICK: Duration = Duration::from_millis(100);

/// Runs `work` on a worker thread, watched as the module docs say; nothing partial is returned
/// when it is interrupted.
pub fn watched<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&Progress) -> hydrus_core::Result<T> + Send,
) -> PyResult<T> {
    let tracker = Progress::new();
    let callback: Option<Py<PyAny>> = progress.filter(|c| !c.is_none()).map(|c| c.clone().unbind());
    let report = |py: Python<'_>| -> PyResult<()> {
        if let Some(cb) = &callback {
            let (done, total) = tracker.counts();
            cb.call1(py, (done, total))?;
        }
        Ok(())
    };
    let mut raised: Option<PyErr> = None;
    let joined = py.detach(|| {
        let (tx, rx) = channel::<()>();
        std::thread::scope(|s| {
            let tracker = &tracker;
            let worker = s.spawn(move || {
                let out = work(tracker);
                // The receiver may be gone only if the waiting thread panicked.
                let _ = tx.send(());
                out
            });
            while let Err(RecvTimeoutError::Timeout) = rx.recv_timeout(TICK) {
                if raised.is_none() {
                    let tick = Python::attach(|py| {
                        py.check_signals()?;
                        report(py)
                    });
                    if let Err(e) = tick {
                        raised = Some(e);
                        tracker.cancel();
                    }
                }
            }
            worker.join()
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let out = joined.map_err(|_| {
        pyo3::exceptions::PyRuntimeError::new_err("the computation panicked (a bug: please report)")
    })?;
    let value = out.map_err(to_py)?;
    report(py)?;
    Ok(value)
}
