//! Reports of pigoal sweeps, for a paper draft: the paper's Table I (mean ± std over seeds,
//! best in bold, second underlined) with the interquartile mean and its stratified-bootstrap
//! interval as rliable computes it ([`table`]); each goal's success beside every method's
//! ([`per_goal`]); learning curves, success against β and the ablation bars as PNG and SVG
//! ([`plots`]); all from a sweep directory's manifest and run
//! directories ([`results`]), into one Markdown file ([`report`]), a tidy CSV and a LaTeX
//! table ([`formats`]); and the learned goal
//! representations of one agent projected to 2-D ([`goal_map`]). The paper's own Table I
//! ([`paper`]) can stand beside a reproduction's.

mod error;
pub mod formats;
pub mod goal_map;
pub mod paper;
pub mod per_goal;
pub mod plots;
pub mod report;
pub mod results;
pub mod table;

pub use error::ReportError;
pub use formats::Format;
pub use paper::PaperColumn;
pub use report::{ReportOptions, Written, write_report};
pub use results::Metric;
pub use table::TableStep;
