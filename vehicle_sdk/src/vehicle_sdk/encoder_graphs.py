"""The visual encoder's graph split in two, so that a person's body LSTMs run once per person, not per superpixel.

The exported visual encoder is ``H_VIS = f_OF(flow) + α f_Pose(shoulders) + β f_Box(box_size)`` on one row per
temporal superpixel, with the person's shoulders and box repeated on each of its rows (the card's inputs). The
card's reduction is the mean over a person's superpixels, so

    mean_k H_VIS(v_k, k, b) = mean_k f_OF(v_k) + (α f_Pose(k) + β f_Box(b))

exactly: the two body LSTMs need one row per person. :func:`split_visual_encoder` cuts the card's file (fp32 or
int8, same weights, same nodes) into a *flow* graph (``flow`` → ``flow_embedding``) and a *body* graph
(``shoulders``, ``box_size`` → ``body_embedding``), found by what each term of the final sum depends on, so no
node name is assumed. Nothing is written: the card's files and their sha256 stay what the export wrote, and the
distances are those of the whole graph (to float rounding; tests hold them equal).

For five people with eight superpixels each that is 40 + 2 × 5 LSTM rows instead of 3 × 40.
"""

from __future__ import annotations

FLOW_INPUTS = ("flow",)
BODY_INPUTS = ("shoulders", "box_size")
FLOW_OUTPUT = "flow_embedding"
BODY_OUTPUT = "body_embedding"


class GraphSplitError(ValueError):
    """The graph is not a sum of a flow-only term and body-only terms (another architecture)."""


def split_visual_encoder(model_bytes: bytes, output: str = "embedding") -> tuple[bytes, bytes]:
    """The visual encoder ``model_bytes`` as (flow graph, body graph), serialised ONNX.

    Raises:
        GraphSplitError: ``output`` is not a sum whose terms each depend on the flow alone or on the body
            inputs alone.
    """
    import onnx
    from onnx import helper

    model = onnx.load_from_string(model_bytes)
    graph = model.graph
    inputs = {i.name for i in graph.input}
    if not set(FLOW_INPUTS + BODY_INPUTS) <= inputs:
        raise GraphSplitError(f"the graph's inputs are {sorted(inputs)}, not {FLOW_INPUTS + BODY_INPUTS}")
    producer = {name: node for node in graph.node for name in node.output}
    depends: dict[str, frozenset[str]] = {name: frozenset([name]) for name in inputs}
    for node in graph.node:  # ONNX graphs are stored in topological order
        needed = frozenset().union(*(depends.get(name, frozenset()) for name in node.input if name))
        for name in node.output:
            depends[name] = needed

    flow_terms: list[str] = []
    body_terms: list[str] = []

    def collect(name: str) -> None:
        needed = depends.get(name, frozenset())
        if needed and needed <= set(FLOW_INPUTS):
            flow_terms.append(name)
        elif needed and needed <= set(BODY_INPUTS):
            body_terms.append(name)
        elif name in producer and producer[name].op_type == "Add" and len(producer[name].input) == 2:
            for term in producer[name].input:
                collect(term)
        else:
            raise GraphSplitError(f"{name!r} mixes the flow and the body inputs (or depends on none)")

    collect(output)
    if len(flow_terms) != 1 or not body_terms:
        raise GraphSplitError(f"expected one flow term and body terms, found {flow_terms} and {body_terms}")
    sums = [helper.make_node("Identity", [flow_terms[0]], [FLOW_OUTPUT], name="split/flow")]
    body = body_terms[0]
    for index, term in enumerate(body_terms[1:]):
        summed = BODY_OUTPUT if index == len(body_terms) - 2 else f"split/body_sum_{index}"
        sums.append(helper.make_node("Add", [body, term], [summed], name=f"split/body_add_{index}"))
        body = summed
    if len(body_terms) == 1:
        sums.append(helper.make_node("Identity", [body], [BODY_OUTPUT], name="split/body"))
    nodes = list(graph.node) + sums
    return (_subgraph(model, nodes, FLOW_INPUTS, FLOW_OUTPUT).SerializeToString(),
            _subgraph(model, nodes, BODY_INPUTS, BODY_OUTPUT).SerializeToString())


def _subgraph(model, nodes, inputs: tuple[str, ...], output: str):
    """The nodes ``output`` needs (and the initialisers they read) as a model of its own, ``inputs`` to ``output``."""
    from onnx import TensorProto, helper

    producer = {name: node for node in nodes for name in node.output}
    keep: list = []
    seen: set[int] = set()
    wanted = [output]
    while wanted:
        name = wanted.pop()
        node = producer.get(name)
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        keep.append(node)
        wanted.extend(n for n in node.input if n)
    kept = [node for node in nodes if id(node) in seen]  # original (topological) order
    used = {name for node in kept for name in node.input}
    graph = model.graph
    graph_inputs = [i for i in graph.input if i.name in inputs]
    initialisers = [t for t in graph.initializer if t.name in used]
    out = helper.make_tensor_value_info(output, TensorProto.FLOAT, None)
    sub = helper.make_graph(kept, f"{graph.name}/{output}", graph_inputs, [out], initialisers)
    split = helper.make_model(sub, opset_imports=list(model.opset_import), ir_version=model.ir_version,
                              producer_name="vehicle_sdk.encoder_graphs")
    return split
