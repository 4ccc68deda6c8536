//! The stations and elements as one serial chain.

use std::ops::Range;

use super::*;
use crate::model::schema::RawModel;
use crate::model::{ElementId, Link};

impl Validator<'_> {
    /// Order the stations into one serial chain. Returns file indices in chain order and links.
    pub(super) fn chain(
        &self,
        raw: &RawModel,
        ends: &[(ElementId, usize, usize, Range<usize>)],
    ) -> Res<(Vec<usize>, Vec<Link>)> {
        let n = raw.station.len();
        let name = |i: usize| raw.station[i].get_ref().name.get_ref().clone();
        let mut adjacent: Vec<Vec<usize>> = vec![Vec::new(); n]; // indices into ends
        for (e, (_, a, b, span)) in ends.iter().enumerate() {
            for s in [*a, *b] {
                adjacent[s].push(e);
                if adjacent[s].len() > 2 {
                    return Err(self.err(Kind::Topology, span.clone(), format!("station `{}` joins more than two elements: branched trains need gear stages, which this version does not support", name(s)), "a serial chain: every station joins at most two elements"));
                }
            }
        }
        for (e, (_, a, b, span)) in ends.iter().enumerate() {
            if ends[..e]
                .iter()
                .any(|(_, c, d, _)| (c, d) == (a, b) || (c, d) == (b, a))
            {
                return Err(self.err(
                    Kind::Topology,
                    span.clone(),
                    format!(
                        "a second element joins stations `{}` and `{}`",
                        name(*a),
                        name(*b)
                    ),
                    "one element between two stations; combine parallel couplings into one",
                ));
            }
        }
        // Start at the first listed station that is an end of the chain.
        let start = (0..n).find(|&s| adjacent[s].len() <= 1).ok_or_else(|| {
            self.err(
                Kind::Topology,
                raw.station[0].span(),
                "the elements form a closed loop",
                "an open serial chain",
            )
        })?;
        let mut order = vec![start];
        let mut links = Vec::new();
        let mut used = vec![false; ends.len()];
        let mut current = start;
        while let Some(&e) = adjacent[current].iter().find(|&&e| !used[e]) {
            used[e] = true;
            let (element, a, b, _) = &ends[e];
            let (next, reversed) = if *a == current {
                (*b, false)
            } else {
                (*a, true)
            };
            if order.contains(&next) {
                return Err(self.err(
                    Kind::Topology,
                    ends[e].3.clone(),
                    "the elements form a closed loop",
                    "an open serial chain",
                ));
            }
            links.push(Link {
                element: *element,
                left: order.len() - 1,
                reversed,
            });
            order.push(next);
            current = next;
        }
        if let Some(s) = (0..n).find(|s| !order.contains(s)) {
            return Err(self.err(
                Kind::Topology,
                raw.station[s].span(),
                format!(
                    "station `{}` is not connected to station `{}`: the train is disconnected",
                    name(s),
                    name(start)
                ),
                "one connected chain of shafts and couplings",
            ));
        }
        Ok((order, links))
    }
}
