//! `edan report`: a recording's metrics, recomputed from its states and (when the run was
//! simulated) its ground truth, with its loop statistics.

use crate::metrics::Metrics;
use edan_runtime::replay::Recording;
use std::collections::BTreeMap;

/// The run's metrics from a recording, plus its loop statistics.
pub fn report(rec: &Recording) -> BTreeMap<String, f64> {
    let mut m = Metrics::new();
    let dt = match (rec.sensor.first(), rec.sensor.get(1)) {
        (Some(a), Some(b)) => (b.stamp.time_ns - a.stamp.time_ns) as f64 * 1e-9,
        _ => 1e-3,
    };
    // What the recorded scenario says about measuring (as `edan sim run` used it).
    if let Ok(sc) = toml::from_str::<crate::scenario::Scenario>(&rec.info.scenario_toml) {
        m.tracking_from = (sc.measure_from / dt).round() as u64;
        m.injected_at = edan_sim::faults::Faults::new(&sc.fault, dt).ok().and_then(|f| f.first_tick());
    }
    // The recorded configuration's contact bound (the stop's latency is measured from it).
    if let Ok(cfg) = toml::from_str::<toml::Table>(&rec.info.config_toml) {
        let c = cfg.get("control").and_then(|c| c.get("contact"));
        if c.is_some() && c.and_then(|c| c.get("enabled")).and_then(|e| e.as_bool()) != Some(false) {
            m.contact_bound = c.and_then(|c| c.get("force")).and_then(|f| f.as_float()).unwrap_or(f64::INFINITY);
        }
    }
    for (i, s) in rec.state.iter().enumerate() {
        m.update(s, rec.truth.get(i), dt);
    }
    let mut out = m.finish();
    let last = rec.stats.last().copied().unwrap_or_default();
    out.insert("deadline_misses".into(), last.deadline_misses as f64);
    out.insert("record_drops".into(), last.record_drops as f64);
    out.insert("tick_max_us".into(), last.max_ns as f64 * 1e-3);
    out.insert("ticks".into(), rec.state.len() as f64);
    out.insert("events".into(), rec.events.values().map(|e| e.count as f64).sum());
    out
}
