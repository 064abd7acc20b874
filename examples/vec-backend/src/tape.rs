//! The gradient tape: each tracked tensor points at the [`Node`] that made it, and
//! [`backward`] walks those nodes from the loss, latest first, handing each node's gradient
//! to its backward closure.

use std::cmp::Reverse;
use std::collections::{HashMap, HashSet};
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::VecTensor;

/// Given the gradient of an operation's result and an input's index `i`, input `i`'s
/// gradient (shaped as that input).
pub(crate) type Backward = Box<dyn Fn(&[f32], usize) -> Vec<f32>>;

/// One leaf or one recorded operation. Ids grow with creation, so an operation's inputs have
/// smaller ids than the operation itself: descending ids are a topological order.
pub(crate) struct Node {
    id: u64,
    inputs: Vec<VecTensor>,
    /// `None` for a leaf, whose gradient [`backward`] reports.
    backward: Option<Backward>,
}

static NEXT_ID: AtomicU64 = AtomicU64::new(0);

impl Node {
    /// A parameter: gradients stop and are reported here.
    pub(crate) fn leaf() -> Rc<Node> {
        Self::new(Vec::new(), None)
    }

    /// An operation on `inputs`.
    pub(crate) fn op(inputs: Vec<VecTensor>, backward: Backward) -> Rc<Node> {
        Self::new(inputs, Some(backward))
    }

    fn new(inputs: Vec<VecTensor>, backward: Option<Backward>) -> Rc<Node> {
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        Rc::new(Node {
            id,
            inputs,
            backward,
        })
    }

    pub(crate) fn id(&self) -> u64 {
        self.id
    }
}

/// The gradients of the `[1, 1]` tensor `loss` for every leaf it depends on, by leaf id.
pub(crate) fn backward(loss: &VecTensor) -> HashMap<u64, Vec<f32>> {
    let mut leaves = HashMap::new();
    let Some(root) = &loss.node else {
        return leaves;
    };
    // Every node the loss depends on, latest first.
    let mut order = Vec::new();
    let mut seen = HashSet::new();
    let mut stack = vec![root.clone()];
    while let Some(node) = stack.pop() {
        if seen.insert(node.id) {
            stack.extend(node.inputs.iter().filter_map(|t| t.node.clone()));
            order.push(node);
        }
    }
    order.sort_unstable_by_key(|n| Reverse(n.id));

    // Each node's gradient is complete once every later node has passed its share on.
    let mut grads: HashMap<u64, Vec<f32>> = HashMap::from([(root.id, vec![1.0])]);
    for node in order {
        let Some(g) = grads.remove(&node.id) else {
            continue;
        };
        let Some(backward) = &node.backward else {
            leaves.insert(node.id, g);
            continue;
        };
        for (i, input) in node.inputs.iter().enumerate() {
            let Some(input_node) = &input.node else {
                continue;
            };
            let share = backward(&g, i);
            match grads.get_mut(&input_node.id) {
                Some(acc) => acc.iter_mut().zip(share).for_each(|(a, s)| *a += s),
                None => {
                    grads.insert(input_node.id, share);
                }
            }
        }
    }
    leaves
}
