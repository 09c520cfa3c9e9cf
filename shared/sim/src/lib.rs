//! Running the crane-vessel DP loop: the in-process reference runner, the per-tick rows and
//! their CSV form, metrics (eq. 67, RMSE, max, lag), reports with the paper's tables, and plots.

pub mod agreement;
pub mod capability;
pub mod check;
pub mod closed_loop;
pub mod columnar;
pub mod estimators;
pub mod fastfmt;
pub mod memory;
pub mod metrics;
pub mod observe;
pub mod outcome;
pub mod plots;
pub mod record;
pub mod report;
pub mod run;
pub mod series;
pub mod sweep;

pub use closed_loop::ClosedLoop;
pub use record::TickRecord;
pub use run::{Metrics, RunInfo, RunOptions, simulate};
pub use series::Series;
