"""The ``tagbert eval`` suites as evaluator objects, in the shape of sentence-transformers'
``SentenceEvaluator``: each takes its data in ``__init__`` (built once, before any model runs, so
that every model sees exactly the same tagset strings), returns one model's results from
``__call__(embed, model)`` (``embed(list[str]) -> (n, d)``) and gives its report table rows with
:meth:`Evaluator.rows`.

Suites (in order of importance):

* ``sensitivity``: one meaningful edit (lanes±1, oneway flipped, highway class, maxspeed, surface,
  amenity, shop, bridge/tunnel removed) or one irrelevant edit (name, address, phone, website,
  wikidata, source/import tags dropped) of real tagsets; mean cosine(base, edited) per edit type and,
  per meaningful edit, triplet accuracy P(cos(base, irrelevant edit) > cos(base, meaningful edit)).
  Run on the held-out (validation-group) tagsets and on the run's tagsets
  (:mod:`tagbert.evaluation.sensitivity`).
* ``retrieval``: held-out members as queries; corpus = held-out members + validation-pair positives
  and one-edit negatives; relevant = same relevant subset. MRR@10, nDCG@10, Recall@1/10
  (:mod:`tagbert.evaluation.retrieval`).
* ``neighbors``: faiss k-NN over all unique tagsets; share of neighbors in the query's relevant group,
  with its primary feature (key=value) and its primary key (:mod:`tagbert.evaluation.neighbors`).
* ``linear_probes``: logistic regression on frozen embeddings: road class, oneway, lanes, crossing
  (:mod:`tagbert.evaluation.linear_probes`).
* ``generalisation``: the sensitivity edits per source on data training never saw (held-out presets,
  a held-out real extract, held-out irrelevant-key families) beside the in-domain figures
  (:mod:`tagbert.evaluation.generalisation`).
* ``class_separation``: the bare tagsets of each word-valued key's values (``amenity=pharmacy``,
  ``amenity=bar``, ...) from the iD presets; mean pairwise cosine and the share of pairs above
  0.90 / 0.95, the most confused pairs in metrics.json (:mod:`tagbert.evaluation.class_separation`).
* ``poi_retrieval``: chain, brand and operator tagsets of the run's held-out POI presets (``shop``,
  ``amenity``, ``cuisine`` ...) with 1-10 generated irrelevant tags; queries retrieve the tagsets with
  the same relevant tags among at least 5,000; MRR@10 and recall@10 per bucket of the query's
  irrelevant-tag count (:mod:`tagbert.evaluation.poi_retrieval`).
* ``value_identification`` and ``rank_invariance``: ranks, not absolute cosines (issue 37): is a
  tagset with irrelevant tags nearest its own class value, and is an irrelevant edit nearer its
  base than the base's meaningful edits and class siblings (:mod:`tagbert.evaluation.value_identification`,
  :mod:`tagbert.evaluation.rank_invariance`).
* ``figures``: cosine heat map on a fixed panel, 2-D PCA by primary key, training loss curve
  (:mod:`tagbert.evaluation.figures`).

The held-out one-edit triplets that training reports are an evaluator for the trainer instead:
:func:`tagbert.evaluation.triplets.heldout_triplet_evaluator`.
"""
from __future__ import annotations

from pathlib import Path

from ..relevance import KeyMatcher
from ..tags import Tagset
from .class_separation import class_separation_scores, class_texts, class_values
from .run_data import RunData
from .figures import plot_heatmap, plot_loss, plot_pca
from .generalisation import build_generalisation, generalisation_edits, generalisation_rows, generalisation_scores
from .linear_probes import linear_probe_scores
from ..inference.specs import EvalModel
from .neighbors import neighbor_scores
from .poi_retrieval import BUCKETS, build_poi_retrieval, poi_retrieval_scores
from .retrieval import build_retrieval, retrieval_scores
from .sensitivity import build_edits, sensitivity_scores

SUITES = ("sensitivity", "retrieval", "neighbors", "linear_probes", "generalisation", "class_separation",
          "poi_retrieval", "value_identification", "rank_invariance", "figures")
Row = tuple[str, str, float, str]   # (table title, row label, value, the table's note)


class Evaluator:
    """One suite. ``name`` is its ``--suites`` name; ``files`` the files it has written."""

    name = ""

    def __init__(self):
        self.files: list[str] = []

    def __call__(self, embed, model: EvalModel | None = None) -> dict:
        """One model's results, keyed as in metrics.json (``results.<model>``)."""
        raise NotImplementedError

    def rows(self, results: dict) -> list[Row]:
        """The report rows of this suite from one model's results (a dict holding what
        :meth:`__call__` returned)."""
        return []


class RunSetEvaluator(Evaluator):
    """A suite whose set is built once from a run folder (``build``) and scored for each model
    (``score``); its results sit under its own name."""

    build = score = None   # staticmethod(build_...(run_dir, data, matcher, *, seed)), staticmethod(..._scores)

    def __init__(self, run_dir, data, matcher: KeyMatcher, *, seed: int = 0):
        super().__init__()
        self.set = self.build(run_dir, data, matcher, seed=seed)

    def __call__(self, embed, model=None) -> dict:
        return {self.name: self.score(embed, self.set)}


class Sensitivity(Evaluator):
    """One-edit sensitivity on each named set of bases (``heldout``, ``all``)."""

    name = "sensitivity"
    BASES = {"heldout": "members of held-out (validation) groups", "all": "the run tagsets"}

    def __init__(self, bases: dict[str, list[Tagset]], seed: int = 0, matcher: KeyMatcher | None = None):
        super().__init__()
        self.edits = {src: build_edits(b, seed, matcher) for src, b in bases.items()}

    def __call__(self, embed, model=None) -> dict:
        return {f"sensitivity_{src}": sensitivity_scores(embed, es) if es.base else {}
                for src, es in self.edits.items()}

    def rows(self, results: dict) -> list[Row]:
        out: list[Row] = []
        for src, bases in self.BASES.items():
            s = results.get(f"sensitivity_{src}")
            if not s:
                continue
            note = ("mean cos(base, edited); meaningful edits should be low, irrelevant edits high. "
                    f"Bases: {bases}.")
            out += [(f"sensitivity: mean cosine ({src})", f"{name} (n={v['n']})", v["mean_cos"], note)
                    for name, v in s.items() if v.get("n")]
            note = ("triplet accuracy P(cos(base, irrelevant edit) > cos(base, meaningful edit)), "
                    "ties count as failures; 0.5 is chance for a random direction, 0 for a constant model.")
            out += [(f"sensitivity: triplet accuracy ({src})", f"{name} (n={v['n']})", v["triplet_accuracy"], note)
                    for name, v in s.items() if "triplet_accuracy" in v and v.get("n")]
        return out


class Retrieval(Evaluator):
    name = "retrieval"

    def __init__(self, data: RunData, matcher: KeyMatcher | None = None, k: int = 10):
        super().__init__()
        self.corpus, self.k = build_retrieval(data, matcher), k

    def __call__(self, embed, model=None) -> dict:
        return {"retrieval": retrieval_scores(embed, self.corpus, self.k)}

    def rows(self, results: dict) -> list[Row]:
        if "retrieval" not in results:
            return []
        rr = results["retrieval"]
        note = (f"{rr['queries']} held-out queries, corpus of {rr['corpus']} held-out texts (members, "
                "validation-pair positives and one-edit negatives); relevant = same relevant subset.")
        return [("retrieval (held-out groups)", key, rr[key], note)
                for key in (f"mrr@{self.k}", f"ndcg@{self.k}", "recall@1", f"recall@{self.k}")]


class Neighbors(Evaluator):
    name = "neighbors"

    def __init__(self, tagsets: list[Tagset], k: int = 10, matcher: KeyMatcher | None = None):
        super().__init__()
        self.tagsets, self.k, self.matcher = tagsets, k, matcher

    def __call__(self, embed, model=None) -> dict:
        return {"neighbors": neighbor_scores(embed, self.tagsets, self.k, self.matcher)}

    def rows(self, results: dict) -> list[Row]:
        if "neighbors" not in results:
            return []
        nb = results["neighbors"]
        note = (f"faiss inner product over unit vectors, {nb['queries']} unique tagsets as queries; "
                f"share of the {self.k} nearest neighbors (self excluded). Upper bound for same_group: "
                f"{nb['max_possible_same_group']:.3f} (most groups have one member).")
        return [("nearest neighbors", key, v, note) for key, v in nb.items() if key.startswith("same_")]


class LinearProbes(Evaluator):
    name = "linear_probes"

    def __init__(self, tagsets: list[Tagset], seed: int = 0):
        super().__init__()
        self.tagsets, self.seed = tagsets, seed

    def __call__(self, embed, model=None) -> dict:
        return {"linear_probes": linear_probe_scores(embed, self.tagsets, self.seed)}

    def rows(self, results: dict) -> list[Row]:
        title = "linear probes (test accuracy)"
        note = ("logistic regression on frozen unit embeddings of the run tagsets (the tag itself is in "
                "the input: this measures linear decodability); fixed 70/30 split, seed 0.")
        out: list[Row] = []
        for task, v in results.get("linear_probes", {}).items():
            if "accuracy" in v:
                out.append((title, f"{task} (n={v['n']}, test={v['test']})", v["accuracy"], note))
                out.append((title, f"{task}: majority class", v["majority_accuracy"], note))
        return out


class Generalisation(Evaluator):
    """The evaluation sets of :func:`~tagbert.evaluation.generalisation.build_generalisation`
    (``data``: the whole run, synthetic sources included)."""

    name = "generalisation"

    def __init__(self, run_dir: str | Path, data: RunData, matcher: KeyMatcher, *, seed: int = 0,
                 max_bases: int = 1500):
        super().__init__()
        self.sets = build_generalisation(run_dir, data, matcher, seed=seed, max_bases=max_bases)
        self.edits = generalisation_edits(self.sets, seed, matcher)

    def __call__(self, embed, model=None) -> dict:
        return {"generalisation": generalisation_scores(embed, self.sets, edits=self.edits)}

    def rows(self, results: dict) -> list[Row]:
        note = ("one-edit sensitivity per evaluation set: in-domain = held-out groups of the run's own sources; "
                "held-out presets / extract / families = data and irrelevant keys training never saw "
                "(tagbert/evaluation/generalisation.py).")
        return [("generalisation (per source)", row, v, note)
                for row, v in generalisation_rows(results.get("generalisation") or {})]


class ClassSeparation(Evaluator):
    """Bare tagsets of every value of the word-valued keys (no run data: the shipped iD presets)."""

    name = "class_separation"

    def __init__(self):
        super().__init__()
        self.values = class_values()
        self.texts = class_texts(self.values)

    def __call__(self, embed, model=None) -> dict:
        return {"class_separation": class_separation_scores(embed, self.texts, self.values)}

    def rows(self, results: dict) -> list[Row]:
        note = ("pairwise cosine of the bare tagsets of a key's values (iD presets; cuisine on a restaurant, "
                "surface on a residential road); distinct values should be far apart. The most confused "
                "pairs are in metrics.json.")
        out: list[Row] = []
        for key, v in (results.get("class_separation") or {}).items():
            label = f"{key} ({v['values']} values)"
            out.append(("class separation: mean pairwise cosine", label, v["mean_cos"], note))
            out.append(("class separation: share of pairs above 0.90", label, v["share_above_0.90"], note))
        return out


class PoiRetrieval(Evaluator):
    """Chain tagsets of the run's held-out POI presets (no run tagsets: the presets and the
    irrelevant-tag generator, with the run's held-out families excluded)."""

    name = "poi_retrieval"

    def __init__(self, run_dir: str | Path, matcher: KeyMatcher, *, seed: int = 0, k: int = 10):
        super().__init__()
        self.set, self.k = build_poi_retrieval(run_dir, matcher, seed=seed), k

    def __call__(self, embed, model=None) -> dict:
        return {"poi_retrieval": poi_retrieval_scores(embed, self.set, self.k)}

    def rows(self, results: dict) -> list[Row]:
        r = results.get("poi_retrieval")
        if not r:
            return []
        note = (f"{r['all']['queries']} queries among {r['corpus']} chain/brand/operator tagsets of {r['presets']} "
                f"held-out POI presets ({r['classes']} relevant tagsets); relevant = the other tagsets with the same "
                "relevant tags; bucket = the query's number of irrelevant tags (tagbert/evaluation/poi_retrieval.py).")
        out: list[Row] = []
        for bucket in ("all", *(name for name, _, _ in BUCKETS)):
            if bucket in r:
                label = (f"{bucket} irrelevant tags (n={r[bucket]['queries']})" if bucket != "all"
                         else f"all queries (n={r['all']['queries']})")
                out.append((f"POI retrieval: mrr@{self.k}", label, r[bucket][f"mrr@{self.k}"], note))
                out.append((f"POI retrieval: recall@{self.k}", label, r[bucket][f"recall@{self.k}"], note))
        return out


class Figures(Evaluator):
    """Per model: the cosine heat map of ``panel``, the PCA of ``tagsets`` and, for a model folder
    with a train_log.jsonl, its loss curve, as PNGs in ``out_dir`` (named by ``slugs``, one per
    model name: :func:`~tagbert.evaluation.figures.slugs_for`). No results, no rows."""

    name = "figures"

    def __init__(self, panel: list[str], tagsets: list[Tagset], out_dir: Path, slugs: dict[str, str]):
        super().__init__()
        self.panel, self.tagsets, self.out, self.slugs = panel, tagsets, Path(out_dir), slugs

    def __call__(self, embed, model: EvalModel | None = None) -> dict:
        slug = self.slugs[model.name]
        self.files.append(str(plot_heatmap(embed, self.panel, self.out / f"heatmap_{slug}.png", model.name)))
        self.files.append(str(plot_pca(embed, self.tagsets, self.out / f"pca_{slug}.png", model.name)))
        if model.folder is not None and (model.folder / "train_log.jsonl").is_file():
            p = plot_loss(model.folder / "train_log.jsonl", self.out / f"loss_{slug}.png", model.name)
            if p is not None:
                self.files.append(str(p))
        return {}
