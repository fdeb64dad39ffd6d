//! The JSON Schemas embedded in every recording. The Foxglove ones are pinned, self-contained
//! copies (see `monitor/schemas/README.md`); the genswarms ones describe our own channels.
//! They are compiled in, so nothing outside the binary is read at run time.

/// `foxglove.PointCloud`.
pub const POINT_CLOUD: &str = include_str!("../../schemas/PointCloud.json");
/// `genswarms.TickMetrics`.
pub const TICK_METRICS: &str = include_str!("../../schemas/genswarms.TickMetrics.json");
/// `genswarms.EpisodeEvent`.
pub const EPISODE_EVENT: &str = include_str!("../../schemas/genswarms.EpisodeEvent.json");
/// `genswarms.LatencyWindow`.
pub const LATENCY_WINDOW: &str = include_str!("../../schemas/genswarms.LatencyWindow.json");
/// `genswarms.ProcessUsage`.
pub const PROCESS_USAGE: &str = include_str!("../../schemas/genswarms.ProcessUsage.json");
/// `genswarms.CueEvent`.
pub const CUE_EVENT: &str = include_str!("../../schemas/genswarms.CueEvent.json");

#[cfg(test)]
mod tests {
    #[test]
    fn embedded_schemas_are_json_objects_with_their_titles() {
        for (text, title) in [
            (super::POINT_CLOUD, "foxglove.PointCloud"),
            (super::TICK_METRICS, "genswarms.TickMetrics"),
            (super::EPISODE_EVENT, "genswarms.EpisodeEvent"),
            (super::LATENCY_WINDOW, "genswarms.LatencyWindow"),
            (super::PROCESS_USAGE, "genswarms.ProcessUsage"),
            (super::CUE_EVENT, "genswarms.CueEvent"),
        ] {
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(v["title"], title);
            assert!(!text.contains("$ref"), "{title} must be self-contained");
        }
    }
}
