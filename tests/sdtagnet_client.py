"""SDTagNet's calling convention for its tag encoder, as a script run in either environment.

``python sdtagnet_client.py MODEL_FOLDER TEXTS.json OUT.npy``: tokenises the texts with
``AutoTokenizer.from_pretrained(folder)(texts, padding=True)``, turns each row of ``input_ids``,
``token_type_ids`` and ``attention_mask`` into a tensor, pads them with 0 and cuts them at 256
tokens with ``nn.utils.rnn.pad_sequence(...)[..., :256]``, and calls
``SentenceTransformer(folder).forward(features)['sentence_embedding']``: what SDTagNet's data
loader and map encoder do (``immel-f/SDTagNet``: ``av2_offlinemap_dataset.py``,
``osm_map_encoder.py``). It uses nothing from tagbert, so it runs in SDTagNet's environment
(sentence-transformers 3.2.1, transformers 4.46.3) as in today's. Prints the library versions.
"""
import json
import sys

import numpy as np
import sentence_transformers
import torch
import transformers
from sentence_transformers import SentenceTransformer
from torch import nn
from transformers import AutoModel, AutoTokenizer

MAX_TOKENS, PAD = 256, 0


def main(folder: str, texts_path: str, out_path: str) -> None:
    texts = json.loads(open(texts_path, encoding="utf-8").read())
    enc = AutoTokenizer.from_pretrained(folder)(texts, padding=True)
    features = {key: nn.utils.rnn.pad_sequence([torch.tensor(row) for row in enc[key]], batch_first=True,
                                               padding_value=PAD)[..., :MAX_TOKENS]
                for key in ("input_ids", "token_type_ids", "attention_mask")}
    model = SentenceTransformer(folder, device="cpu").eval()
    with torch.no_grad():
        emb = model.forward(features)["sentence_embedding"]
    AutoModel.from_pretrained(folder)  # the third loader SDTagNet's users reach for
    np.save(out_path, emb.numpy())
    print(json.dumps({"transformers": transformers.__version__,
                      "sentence_transformers": sentence_transformers.__version__, "torch": torch.__version__}))


if __name__ == "__main__":
    main(*sys.argv[1:4])
