//! Plain-text tables of evaluation results: the paper's column order for pooled metrics, and one
//! metric per held-out town.

use super::cv::CvResult;
use super::metrics::Metrics;

/// Header of [`row`].
pub fn header() -> String {
    format!(
        "{:<28} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "model", "OT-F1", "wMOTA", "PIC", "OT-F1-1s", "OT-F1-2s", "OT-F1-3s"
    )
}

/// One model's metrics in the paper's column order.
pub fn row(name: &str, m: &Metrics) -> String {
    format!(
        "{:<28} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>9.2}",
        name, m.ot_f1, m.wmota, m.pic, m.ot_f1_1s, m.ot_f1_2s, m.ot_f1_3s
    )
}

/// Held-out OT-F1 per town (columns) for each model (rows), with the mean and standard deviation
/// across towns. All results must come from the same folds.
pub fn per_town(results: &[(String, &CvResult)]) -> String {
    let Some((_, first)) = results.first() else { return String::new() };
    let mut lines = vec![format!(
        "{:<28}{} {:>13}",
        "OT-F1 per held-out town",
        first.towns.iter().map(|t| format!(" {:>6}", t.town)).collect::<String>(),
        "mean +- std"
    )];
    for (name, r) in results {
        let cells: String = r.towns.iter().map(|t| format!(" {:>6.2}", t.metrics.ot_f1)).collect();
        lines.push(format!("{name:<28}{cells} {:>6.2} +- {:>4.2}", r.spread.ot_f1.mean, r.spread.ot_f1.std));
    }
    let counts: String = first.towns.iter().map(|t| format!(" {:>6}", t.metrics.scenarios)).collect();
    lines.push(format!("{:<28}{counts}", "(scenarios)"));
    lines.join("\n")
}
