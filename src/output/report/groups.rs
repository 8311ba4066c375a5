//! One model's rows grouped by the values of the axes other than the speed: what the report's
//! tables, its resonance search and the plots iterate over.

use super::other_axes;
use crate::output::parquet::{ResultRow, ResultTable};
use crate::record::SweptValue;

/// One model's rows grouped by the values of the other axes ([`groups`]): the rows sorted
/// once, each group a slice of them, so that a file with a group per row (a Latin hypercube)
/// costs no allocation per group.
#[derive(Debug, Clone)]
pub struct Groups<'a> {
    axes: &'a [String],
    /// The other axes' indices in `axes`.
    others: Vec<usize>,
    /// The model's rows sorted by group, then speed, then instance id.
    rows: Vec<&'a ResultRow>,
    /// Where each group starts in `rows`, and `rows.len()` last.
    starts: Vec<usize>,
}

impl<'a> Groups<'a> {
    pub fn len(&self) -> usize {
        self.starts.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Group `g` (in the groups' order), if there is one.
    pub fn get(&self, g: usize) -> Option<Group<'_, 'a>> {
        (g < self.len()).then(|| Group {
            groups: self,
            rows: &self.rows[self.starts[g]..self.starts[g + 1]],
        })
    }

    pub fn iter(&self) -> impl Iterator<Item = Group<'_, 'a>> {
        (0..self.len()).filter_map(|g| self.get(g))
    }
}

/// A group of rows sharing the values of the other axes, sorted by speed then instance id.
#[derive(Debug, Clone, Copy)]
pub struct Group<'g, 'a> {
    groups: &'g Groups<'a>,
    pub rows: &'g [&'a ResultRow],
}

impl Group<'_, '_> {
    /// Whether the plan has other axes than the speed (else the one group is every row).
    pub fn is_labelled(&self) -> bool {
        !self.groups.others.is_empty()
    }

    /// (key, value) of the other axes.
    pub fn label(&self) -> Vec<(String, SweptValue)> {
        let first = self.rows[0];
        let axes = self.groups.axes;
        self.groups
            .others
            .iter()
            .map(|&j| (axes[j].clone(), first.values[j].clone()))
            .collect()
    }

    pub fn describe(&self) -> String {
        if !self.is_labelled() {
            return "(all rows)".into();
        }
        self.label()
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Rows of `model` grouped by the values of the other axes (groups sorted by those values,
/// rows within a group by speed, then instance id). By sorting, in parallel, not by a map:
/// a 10⁷-row file's report stays within seconds.
pub fn groups<'a>(table: &'a ResultTable, model: &str) -> Groups<'a> {
    let others = other_axes(table);
    let rows: Vec<&ResultRow> = table
        .rows
        .iter()
        .filter(|r| r.summary.label() == model)
        .collect();
    let rows = sort_by_group(rows, &others);
    let same_group = |a: &ResultRow, b: &ResultRow| {
        others
            .iter()
            .all(|&j| cmp_values(&a.values[j], &b.values[j]).is_eq())
    };
    let mut starts: Vec<usize> = (0..rows.len())
        .filter(|&i| i == 0 || !same_group(rows[i - 1], rows[i]))
        .collect();
    starts.push(rows.len());
    Groups {
        axes: &table.axes,
        others,
        rows,
        starts,
    }
}

/// `rows` sorted by the values of the axes `others`, then speed, then instance id, in
/// parallel. Where those values are all numbers, each row's key is laid out flat first, so that
/// the sort compares numbers in one array rather than following every row.
fn sort_by_group<'a>(mut rows: Vec<&'a ResultRow>, others: &[usize]) -> Vec<&'a ResultRow> {
    use rayon::slice::ParallelSliceMut;
    let numeric = rows.iter().all(|r| {
        others
            .iter()
            .all(|&j| !matches!(r.values[j], SweptValue::Str(_)))
    });
    if !numeric {
        rows.par_sort_unstable_by(|a, b| {
            others
                .iter()
                .map(|&j| cmp_values(&a.values[j], &b.values[j]))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
                .then(a.summary.speed_kmh.total_cmp(&b.summary.speed_kmh))
                .then(a.instance_id.cmp(&b.instance_id))
        });
        return rows;
    }
    let width = others.len() + 2;
    let keys: Vec<f64> = rows
        .iter()
        .flat_map(|r| {
            let values = others.iter().map(|&j| r.values[j].as_f64());
            // Ids are below 2⁵³ (a plan has at most 5·10⁷ instances): exact as f64.
            values.chain([r.summary.speed_kmh, r.instance_id as f64])
        })
        .collect();
    let key = |i: usize| &keys[i * width..(i + 1) * width];
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.par_sort_unstable_by(|&a, &b| {
        key(a)
            .iter()
            .zip(key(b))
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    order.into_iter().map(|i| rows[i]).collect()
}

/// Swept values in order: numbers (and booleans) by value, then strings.
pub(super) fn cmp_values(a: &SweptValue, b: &SweptValue) -> std::cmp::Ordering {
    match (a, b) {
        (SweptValue::Str(x), SweptValue::Str(y)) => x.cmp(y),
        (SweptValue::Str(_), _) => std::cmp::Ordering::Greater,
        (_, SweptValue::Str(_)) => std::cmp::Ordering::Less,
        (x, y) => x.as_f64().total_cmp(&y.as_f64()),
    }
}

/// The number of distinct values ([`cmp_values`]), sorted in parallel: as plain numbers where
/// there is no string among them.
pub(super) fn distinct_count<'a>(values: impl Iterator<Item = &'a SweptValue> + Clone) -> usize {
    use rayon::slice::ParallelSliceMut;
    if values.clone().any(|v| matches!(v, SweptValue::Str(_))) {
        let mut all: Vec<&SweptValue> = values.collect();
        all.par_sort_unstable_by(|a, b| cmp_values(a, b));
        all.dedup_by(|a, b| cmp_values(a, b).is_eq());
        return all.len();
    }
    let mut numbers: Vec<f64> = values.map(SweptValue::as_f64).collect();
    numbers.par_sort_unstable_by(f64::total_cmp);
    numbers.dedup_by(|a, b| a.total_cmp(b).is_eq());
    numbers.len()
}
