//! The summary of one run, with the names shared by `simulate --json`, the sweep Parquet
//! columns and the report.

use crate::engine::RunResult;
use polars::prelude::*;
use serde::Serialize;

/// A value type of a result column: how a column of it is written and read.
pub trait ColumnValue: Sized {
    /// The Parquet column type, as the docs name it.
    const TYPE: &'static str;
    /// The column `name` of `values`.
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a Self>) -> Column
    where
        Self: 'a;
    /// The values of `column` (nulls only in an `Option` column).
    fn read(column: &Column) -> PolarsResult<Vec<Self>>;
    /// `rows` values of a column the file lacks ([`ADDED_LATER`]): NaN or null.
    fn absent(rows: usize) -> Vec<Self> {
        let _ = rows;
        unreachable!("only the Float64 and collector columns of ADDED_LATER are read as absent")
    }
    /// The value as one number, for the columns that are one ([`RunSummary::number`]): NaN for
    /// a null; `None` for text, flags and lists.
    fn number(&self) -> Option<f64> {
        None
    }
}

impl ColumnValue for f64 {
    const TYPE: &'static str = "Float64";
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a f64>) -> Column {
        Column::new(name.into(), values.copied().collect::<Vec<f64>>())
    }
    fn read(column: &Column) -> PolarsResult<Vec<f64>> {
        Ok(column.f64()?.into_no_null_iter().collect())
    }
    fn absent(rows: usize) -> Vec<f64> {
        vec![f64::NAN; rows]
    }
    fn number(&self) -> Option<f64> {
        Some(*self)
    }
}

/// A value that a run may not have (the bracket uplift of a rail without brackets): a null.
impl ColumnValue for Option<f64> {
    const TYPE: &'static str = "Float64 or null";
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a Option<f64>>) -> Column {
        Column::new(name.into(), values.copied().collect::<Vec<Option<f64>>>())
    }
    fn read(column: &Column) -> PolarsResult<Vec<Option<f64>>> {
        Ok(column.f64()?.into_iter().collect())
    }
    fn absent(rows: usize) -> Vec<Option<f64>> {
        vec![None; rows]
    }
    fn number(&self) -> Option<f64> {
        Some(self.unwrap_or(f64::NAN))
    }
}

impl ColumnValue for u64 {
    const TYPE: &'static str = "UInt64";
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a u64>) -> Column {
        Column::new(name.into(), values.copied().collect::<Vec<u64>>())
    }
    fn read(column: &Column) -> PolarsResult<Vec<u64>> {
        Ok(column.u64()?.into_no_null_iter().collect())
    }
    /// The one counter of [`ADDED_LATER`] is `collector`: a file written before trains ran
    /// one collector, 0.
    fn absent(rows: usize) -> Vec<u64> {
        vec![0; rows]
    }
    fn number(&self) -> Option<f64> {
        Some(*self as f64)
    }
}

impl ColumnValue for bool {
    const TYPE: &'static str = "Boolean";
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a bool>) -> Column {
        Column::new(name.into(), values.copied().collect::<Vec<bool>>())
    }
    fn read(column: &Column) -> PolarsResult<Vec<bool>> {
        Ok(column.bool()?.into_no_null_iter().collect())
    }
}

impl ColumnValue for String {
    const TYPE: &'static str = "String";
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a String>) -> Column {
        Column::new(
            name.into(),
            values.map(String::as_str).collect::<Vec<&str>>(),
        )
    }
    fn read(column: &Column) -> PolarsResult<Vec<String>> {
        Ok(column
            .str()?
            .into_no_null_iter()
            .map(str::to_string)
            .collect())
    }
}

impl ColumnValue for Vec<f64> {
    const TYPE: &'static str = "List(Float64)";
    fn column<'a>(name: &str, values: impl ExactSizeIterator<Item = &'a Vec<f64>>) -> Column {
        let lists: Vec<&Vec<f64>> = values.collect();
        let total: usize = lists.iter().map(|l| l.len()).sum();
        let mut builder = ListPrimitiveChunkedBuilder::<Float64Type>::new(
            name.into(),
            lists.len(),
            total,
            DataType::Float64,
        );
        for l in lists {
            builder.append_slice(l);
        }
        builder.finish().into_series().into_column()
    }
    fn read(column: &Column) -> PolarsResult<Vec<Vec<f64>>> {
        column
            .list()?
            .into_iter()
            .map(|s| match s {
                Some(s) => Ok(s.f64()?.into_no_null_iter().collect()),
                None => Ok(Vec::new()),
            })
            .collect()
    }
}

/// Result columns added after files were first written: a file without them still reads (as
/// NaN, or null for an optional value), so that `report` takes the results of earlier builds.
pub const ADDED_LATER: &[&str] = &[
    "collector",
    "max_at_m",
    "rail_uplift_max_m",
    "rail_uplift_min_m",
    "support_uplift_max_m",
];

/// One result column as the docs describe it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ColumnDoc {
    pub name: &'static str,
    /// The Parquet type ([`ColumnValue::TYPE`]).
    pub kind: &'static str,
    /// SI unit, `-` for none.
    pub unit: &'static str,
    pub doc: &'static str,
}

/// The one table of a run's reported quantities: it declares [`RunSummary`] (what
/// `simulate --json` prints), [`SUMMARY_COLUMNS`] (what the docs list) and the Parquet
/// writer and reader of these columns, so that a column is named, typed and documented once.
macro_rules! summary_columns {
    ($($(#[doc = $doc:literal])+ $field:ident: $ty:ty, $unit:literal;)*) => {
        /// One run's reported quantities (docs/model.md §9), as `simulate --json` prints them
        /// and as the result columns of a sweep hold them ([`SUMMARY_COLUMNS`]).
        #[derive(Debug, Clone, PartialEq, Serialize)]
        pub struct RunSummary {
            $($(#[doc = $doc])+ #[doc = concat!("\n\nUnit: ", $unit, ".")] pub $field: $ty,)*
        }

        /// The columns of [`RunSummary`], in the order a result file holds them (`model` first,
        /// before the swept keys; the others after them).
        pub const SUMMARY_COLUMNS: &[ColumnDoc] = &[$(ColumnDoc {
            name: stringify!($field),
            kind: <$ty as ColumnValue>::TYPE,
            unit: $unit,
            doc: concat!($($doc),+),
        }),*];

        impl RunSummary {
            /// The names of the columns that hold one number per row (statistics and counts), in
            /// [`SUMMARY_COLUMNS`]' order: the outputs `sensitivity` can take.
            pub fn numeric_columns() -> Vec<&'static str> {
                let mut names = Vec::new();
                $(if <$ty as ColumnValue>::number(&Default::default()).is_some() {
                    names.push(stringify!($field));
                })*
                names
            }

            /// Column `name`'s value as one number (a null as NaN); `None` for an unknown name
            /// and for the columns that are not a number (text, flags, lists).
            pub fn number(&self, name: &str) -> Option<f64> {
                match name {
                    $(stringify!($field) => ColumnValue::number(&self.$field),)*
                    _ => None,
                }
            }

            /// The columns of `rows`, in [`SUMMARY_COLUMNS`]' order.
            pub fn columns(rows: &[&RunSummary]) -> Vec<Column> {
                vec![$(<$ty as ColumnValue>::column(
                    stringify!($field),
                    rows.iter().map(|r| &r.$field),
                )),*]
            }

            /// The summaries of `df`'s rows, each value moved out of its column; a column of
            /// [`ADDED_LATER`] that a file written before it lacks reads as absent (NaN, null).
            pub fn read_columns(df: &DataFrame) -> PolarsResult<Vec<RunSummary>> {
                $(let mut $field = match df.column(stringify!($field)) {
                    Ok(c) => <$ty as ColumnValue>::read(c)?,
                    Err(_) if ADDED_LATER.contains(&stringify!($field)) => {
                        <$ty as ColumnValue>::absent(df.height())
                    }
                    Err(e) => return Err(e),
                }
                .into_iter();)*
                Ok((0..df.height())
                    .map(|_| RunSummary {
                        $($field: $field.next().expect("a column has a value per row"),)*
                    })
                    .collect())
            }
        }
    };
}

summary_columns! {
    /// `linear` or `nonlinear`.
    model: String, "-";
    /// Running speed (swept or not).
    speed_kmh: f64, "km/h";
    /// Which collector of the train the row is (`train.pantograph_offsets`): 0 the leading
    /// one, 1 the next behind it, …; 0 for a single collector.
    collector: u64, "-";
    /// `ok` or `diverged`.
    status: String, "-";
    /// Samples in the evaluation window.
    samples: u64, "-";
    /// F_m, the mean contact force.
    mean_n: f64, "N";
    /// σ, the standard deviation of the contact force.
    std_n: f64, "N";
    /// The largest contact force.
    max_n: f64, "N";
    /// Where the largest contact force acts: the collector's contact point x along the line
    /// (from its start) at the first step of the window that reaches `max_n` (of the filtered
    /// force where a low-pass is set, so later than the unfiltered peak by the filter's delay).
    max_at_m: f64, "m";
    /// The smallest contact force.
    min_n: f64, "N";
    /// F_m + 3σ.
    upper_extreme_n: f64, "N";
    /// F_m − 3σ.
    lower_extreme_n: f64, "N";
    /// Share of the window without contact.
    contact_loss_pct: f64, "%";
    /// Separate losses of contact.
    contact_losses: u64, "-";
    /// The rail's largest displacement at the contact point from its design height over the
    /// window, + away from the collector: on the stiffness rail the spring's deflection F_c / K(x),
    /// on the dynamic rail w(x_c) with its static sag and the brackets' installation displacement.
    rail_uplift_max_m: f64, "m";
    /// The rail's smallest displacement at the contact point over the window (as
    /// `rail_uplift_max_m`; below 0 where the rail sags towards the collector).
    rail_uplift_min_m: f64, "m";
    /// The largest uplift of a bracket over the window, + away from the collector: at each step
    /// the displacement of the bracket nearest the contact point from its static position (the
    /// dynamic rail); null on the stiffness rail, which has no brackets.
    support_uplift_max_m: Option<f64>, "m";
    /// EN 50367-style check σ ≤ 0.3 F_m.
    std_check_ok: bool, "-";
    /// EN 50367-style check F_m − 3σ > 0.
    min_check_ok: bool, "-";
    /// Strongest spectral peaks of F_c − F_m, strongest first.
    peaks_hz: Vec<f64>, "Hz";
    /// Their amplitudes, paired with `peaks_hz`.
    peak_amplitudes_n: Vec<f64>, "N";
    /// Modal frequencies of the linear(ised) collector in contact with K0 (on the dynamic rail,
    /// K0 in series with k_c; the rail's own modes are not among them).
    modes_hz: Vec<f64>, "Hz";
}

impl RunSummary {
    /// The summary of the leading collector's `result` (the only one of a single collector).
    pub fn new(model: &str, speed_kmh: f64, result: &RunResult, modes_hz: &[f64]) -> Self {
        Self::of_collector(model, speed_kmh, 0, result, modes_hz)
    }

    /// One summary per collector of `result`, the leading one first ([`RunResult::trailing`]).
    pub fn per_collector(
        model: &str,
        speed_kmh: f64,
        result: &RunResult,
        modes_hz: &[f64],
    ) -> Vec<Self> {
        let trailing = result.trailing.iter().enumerate();
        std::iter::once(Self::new(model, speed_kmh, result, modes_hz))
            .chain(trailing.map(|(i, r)| Self::of_collector(model, speed_kmh, i + 1, r, modes_hz)))
            .collect()
    }

    fn of_collector(
        model: &str,
        speed_kmh: f64,
        collector: usize,
        result: &RunResult,
        modes_hz: &[f64],
    ) -> Self {
        let s = &result.stats;
        RunSummary {
            model: model.to_string(),
            speed_kmh,
            collector: collector as u64,
            status: result.status.name().to_string(),
            samples: s.samples,
            mean_n: s.mean_n,
            std_n: s.std_n,
            max_n: s.max_n,
            max_at_m: s.max_at_m,
            min_n: s.min_n,
            upper_extreme_n: s.upper_extreme_n(),
            lower_extreme_n: s.lower_extreme_n(),
            contact_loss_pct: s.contact_loss_pct,
            contact_losses: s.contact_losses,
            rail_uplift_max_m: s.rail_uplift_max_m,
            rail_uplift_min_m: s.rail_uplift_min_m,
            support_uplift_max_m: s.support_uplift_max_m,
            std_check_ok: s.std_check_ok(),
            min_check_ok: s.min_check_ok(),
            peaks_hz: result.peaks.iter().map(|p| p.freq_hz).collect(),
            peak_amplitudes_n: result.peaks.iter().map(|p| p.amplitude_n).collect(),
            modes_hz: modes_hz.to_vec(),
        }
    }
}

impl RunSummary {
    /// The model and collector the row is, as the report and the plots name it: the model
    /// (`linear`) for the leading collector, followed by `#` and the number for one behind it
    /// (`linear #1`).
    pub fn label(&self) -> String {
        match self.collector {
            0 => self.model.clone(),
            c => format!("{} #{c}", self.model),
        }
    }

    /// The header of the Table-1-style listing that `table` and `report` print.
    pub fn table_header() -> String {
        format!(
            "{:>10} {:>8} {:>9} {:>8} {:>9} {:>8} {:>9} {:>9} {:>9} {:>7} {:>6} {:>8} {:>8} {:>8}  {}",
            "model",
            "V km/h",
            "mean N",
            "std N",
            "max N",
            "at m",
            "min N",
            "Fm+3σ N",
            "Fm−3σ N",
            "loss %",
            "losses",
            "w max mm",
            "w min mm",
            "w_b mm",
            "peaks Hz"
        )
    }

    /// This run as one line of that listing (where the largest force acts, m; the rail's uplift at the contact, max and min, and
    /// at the nearest bracket in mm, `–` without brackets; peaks in Hz, strongest first; a
    /// status other than `ok` in brackets; the model column is [`RunSummary::label`]).
    pub fn table_line(&self) -> String {
        let model = self.label();
        let peaks: Vec<String> = self.peaks_hz.iter().map(|f| format!("{f:.2}")).collect();
        let mm = |m: Option<f64>| m.map_or("–".to_string(), |m| format!("{:.3}", m * 1e3));
        format!(
            "{:>10} {:>8.2} {:>9.3} {:>8.3} {:>9.3} {:>8.2} {:>9.3} {:>9.3} {:>9.3} {:>7.3} {:>6} {:>8} {:>8} {:>8}  {}{}",
            model,
            self.speed_kmh,
            self.mean_n,
            self.std_n,
            self.max_n,
            self.max_at_m,
            self.min_n,
            self.upper_extreme_n,
            self.lower_extreme_n,
            self.contact_loss_pct,
            self.contact_losses,
            mm(Some(self.rail_uplift_max_m)),
            mm(Some(self.rail_uplift_min_m)),
            mm(self.support_uplift_max_m),
            peaks.join(", "),
            if self.status == "ok" {
                String::new()
            } else {
                format!("  [{}]", self.status)
            }
        )
    }
}
